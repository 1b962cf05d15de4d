//! Write reports/performance/README.md from one `scripts/bench-performance` run: criterion's
//! estimates (target/criterion/{core_step,c_api,fma}) and the JSON/text files the other steps
//! leave in OUT (MODELFREE_BENCH_OUT, default target/bench-performance).
//!
//! Usage: bench-report [REPORT.md]   (default reports/performance/README.md)

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use modelfree_bench::results::{criterion_estimates, load, Estimate};
use modelfree_bench::setup::TAPS;
use modelfree_bench::{out_dir, workspace_root};
use serde_json::Value;

const TARGET_CYCLE_NS: f64 = 500.0;
const TARGET_FLOOR_RATIO: f64 = 3.0;
const TARGET_NUMPY_RATIO: f64 = 100.0;
const TARGET_CLOSED_LOOP: f64 = 1e6;

fn ns(x: f64) -> String {
    if !x.is_finite() {
        "n/a".into()
    } else if x >= 1e4 {
        format!("{:.1} µs", x / 1e3)
    } else if x >= 1e3 {
        format!("{:.2} µs", x / 1e3)
    } else {
        format!("{x:.0} ns")
    }
}

fn yes(ok: bool) -> &'static str {
    if ok {
        "**met**"
    } else {
        "**missed**"
    }
}

fn text(path: &Path) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

struct Data {
    crit: BTreeMap<String, Estimate>,
    out: PathBuf,
}

impl Data {
    /// Best sample (ns per iteration) of a criterion benchmark.
    fn best(&self, id: &str) -> f64 {
        self.crit.get(id).map_or(f64::NAN, |e| e.best)
    }
    /// Median (ns per iteration) of a criterion benchmark.
    fn median(&self, id: &str) -> f64 {
        self.crit.get(id).map_or(f64::NAN, |e| e.median)
    }
    fn json(&self, name: &str) -> Value {
        load(&self.out.join(name)).unwrap_or(Value::Null)
    }
    /// fmi2Instantiate time (s) of a bench-memory configuration ("paper", "1000 taps", ...).
    fn instantiate_s(&self, label: &str) -> f64 {
        self.json("memory.json")
            .as_array()
            .and_then(|a| a.iter().find(|r| r["label"] == label))
            .map_or(f64::NAN, |r| f(&r["instantiate_s"]))
    }
    fn core(&self, regime: &str, taps: usize) -> f64 {
        self.best(&format!("core_step/{regime}/{taps}"))
    }
    fn capi(&self, pattern: &str, regime: &str, taps: usize) -> f64 {
        self.best(&format!("c_api/{pattern}-{regime}/{taps}"))
    }
    /// The Rust pass-through (same FMI layer as the controller).
    fn floor(&self, pattern: &str, label: &str) -> f64 {
        self.best(&format!("c_api/passthrough-{pattern}/{label}"))
    }
    /// The pass-through written in C (benches/c/passthrough.c).
    fn floor_c(&self, pattern: &str, label: &str) -> f64 {
        self.best(&format!("c_api/passthrough_c-{pattern}/{label}"))
    }
    /// "best (median)" of a criterion benchmark.
    fn both(&self, id: &str) -> String {
        format!("{} ({})", ns(self.best(id)), ns(self.median(id)))
    }
    /// (name, multiply-adds per call) of the fma group, with the measured rate (FMA/ns).
    fn rates(&self) -> Vec<(String, f64, f64)> {
        let mut v = Vec::new();
        for (id, e) in &self.crit {
            let Some(name) = id.strip_prefix("fma/") else {
                continue;
            };
            let n: f64 = name
                .rsplit('_')
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(f64::NAN);
            v.push((name.to_string(), n, n / e.best));
        }
        v
    }
    fn rate(&self, prefix: &str) -> f64 {
        self.rates()
            .iter()
            .find(|(n, _, _)| n.starts_with(prefix))
            .map_or(f64::NAN, |r| r.2)
    }
}

/// The clock /proc/cpuinfo reports (MHz).
fn cpu_mhz() -> Option<f64> {
    text(Path::new("/proc/cpuinfo"))?
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1))
        .and_then(|s| s.trim().parse().ok())
}

fn machine(o: &mut String, d: &Data) {
    let cpuinfo = text(Path::new("/proc/cpuinfo")).unwrap_or_default();
    let model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let mhz = cpu_mhz().map_or_else(|| "?".into(), |v| format!("{v}"));
    let flags = cpuinfo
        .lines()
        .find(|l| l.starts_with("flags"))
        .unwrap_or("");
    let has = |f: &str| flags.split_whitespace().any(|x| x == f);
    let nproc = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = text(Path::new("/proc/sys/kernel/osrelease")).unwrap_or_default();
    let rustc = std::process::Command::new("rustc")
        .arg("-V")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let hyper = has("hypervisor");
    // The tree state recorded by scripts/bench-performance when it built everything.
    let tree_txt = text(&d.out.join("tree.txt")).unwrap_or_default();
    let mut tree_lines = tree_txt.lines();
    let head = tree_lines.next().unwrap_or("unknown").to_string();
    let dirty: Vec<String> = tree_lines
        .map(|l| l.get(3..).unwrap_or("").to_string())
        .filter(|l| !l.is_empty())
        .collect();
    let _ = writeln!(o, "## The machine\n");
    let _ = writeln!(o, "| | |\n|---|---|");
    let _ = writeln!(
        o,
        "| CPU | {model} ({mhz} MHz reported{}) |",
        if hyper { ", virtual machine" } else { "" }
    );
    let _ = writeln!(o, "| nproc | {nproc} |");
    let _ = writeln!(
        o,
        "| vector ISA of the CPU | {} |",
        ["sse2", "avx2", "fma", "avx512f"]
            .iter()
            .filter(|f| has(f))
            .copied()
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(o, "| kernel | {} |", kernel.trim());
    let _ = writeln!(o, "| compiler | {rustc} |");
    let _ = writeln!(
        o,
        "| code measured | commit `{}`{} |",
        head.chars().take(100).collect::<String>(),
        if dirty.is_empty() {
            String::new()
        } else {
            format!(", with uncommitted changes in {}", dirty.join(", "))
        }
    );
    let _ = writeln!(o, "| build | workspace `release` profile: opt-level 3, fat LTO, codegen-units 1, panic = unwind; no `-C target-cpu`, so the FMUs use the x86-64 baseline ISA (SSE2, no FMA) |");
    let load = |name: &str| {
        text(&d.out.join(name))
            .unwrap_or_default()
            .split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        o,
        "| load average (1, 5, 15 min) at start / end | {} / {} |",
        load("loadavg_start.txt"),
        load("loadavg_end.txt")
    );
    let _ = writeln!(
        o,
        "\nThe machine is shared: other engineers' builds and tests run on its {nproc} cores while the benchmarks run (see the load average), and interference only ever adds time. Each criterion figure is therefore given as the **best** of its 30 samples (each sample the mean over many iterations, about 30 ms), with the median in parentheses; repeated runs (closed loop, numpy) likewise give their best and median. Raw samples are in target/criterion.\n"
    );
}

fn targets(o: &mut String, d: &Data) {
    let ssg = d.capi("set-step-get", "steady", 100);
    let sgs = d.capi("set-get-step", "steady", 100);
    let ssg_m = d.capi("set-step-get", "moving", 100);
    let sgs_m = d.capi("set-get-step", "moving", 100);
    let f_ssg = d.floor("set-step-get", "1in1out");
    let f_sgs = d.floor("set-get-step", "1in1out");
    let py = d.json("python.json");
    let py100 = py["rows"]
        .as_array()
        .and_then(|r| r.iter().find(|x| x["taps"] == 100))
        .cloned()
        .unwrap_or(Value::Null);
    let (pys, pym) = (f(&py100["steady_ns"]), f(&py100["moving_ns"]));
    let r_core = pys / d.core("steady", 100);
    let r_core_m = pym / d.core("moving", 100);
    let r_capi = pys / sgs;
    let r_capi_m = pym / sgs_m;
    let (r_capi2, r_capi2_m) = (pys / ssg, pym / ssg_m);
    let cl = d.json("closed_loop_rust.json");
    let sps = f(&cl["steps_per_s_best"]);
    let mem = d.json("memory.json");
    let no_alloc = text(&d.out.join("no_alloc.log")).unwrap_or_default();
    let alloc_ok = no_alloc.contains("test result: ok") && !no_alloc.contains("FAILED");
    let ok = |x: f64| x <= TARGET_CYCLE_NS;
    let _ = writeln!(o, "## Targets\n");
    let _ = writeln!(o, "Figures are the best of criterion's 30 samples (each the mean over many iterations), the least disturbed estimate on this shared machine; medians are in the sections below. Verdicts use the best figures.\n");
    let _ = writeln!(
        o,
        "| target | measured (this run) | verdict |\n|---|---|---|"
    );
    let _ = writeln!(
        o,
        "| one control cycle of the 2x2 controller at 100 taps through the C API ≤ 0.5 µs | set → get → doStep: {} with the reference at rest, {} moving; set → doStep → get: {} at rest, {} moving | set → get → doStep at rest {}, moving {}; set → doStep → get at rest {}, moving {} |",
        ns(sgs), ns(sgs_m), ns(ssg), ns(ssg_m),
        yes(ok(sgs)), yes(ok(sgs_m)), yes(ok(ssg)), yes(ok(ssg_m))
    );
    let (c_ssg, c_sgs) = (
        d.floor_c("set-step-get", "1in1out"),
        d.floor_c("set-get-step", "1in1out"),
    );
    let (f4_ssg, f4_sgs) = (
        d.floor("set-step-get", "4in2out"),
        d.floor("set-get-step", "4in2out"),
    );
    let within = |a: f64, b: f64| a <= TARGET_FLOOR_RATIO && b <= TARGET_FLOOR_RATIO;
    let _ = writeln!(
        o,
        "| ≤ 3 × the pass-through cycle of the same harness, same run | at 100 taps, reference at rest, set → get → doStep / set → doStep → get: against the Rust pass-through 1in1out ({} / {}) {:.1} × / {:.1} ×; against the C pass-through 1in1out ({} / {}) {:.1} × / {:.1} ×; against the Rust pass-through moving the same 4 values in and 2 out ({} / {}) {:.1} × / {:.1} × | Rust 1in1out {}, C 1in1out {}, Rust 4in2out {} |",
        ns(f_sgs), ns(f_ssg), sgs / f_sgs, ssg / f_ssg,
        ns(c_sgs), ns(c_ssg), sgs / c_sgs, ssg / c_ssg,
        ns(f4_sgs), ns(f4_ssg), sgs / f4_sgs, ssg / f4_ssg,
        yes(within(sgs / f_sgs, ssg / f_ssg)),
        yes(within(sgs / c_sgs, ssg / c_ssg)),
        yes(within(sgs / f4_sgs, ssg / f4_ssg))
    );
    let _ = writeln!(
        o,
        "| ≥ 100 × faster than the numpy version (the same computation, in-process) | numpy {} per cycle at 100 taps at rest, {} moving: the Rust `Controller::step` is {:.0} × and {:.0} × faster; through the C API, set → get → doStep (one sample per cycle, like numpy's) {:.0} × and {:.0} ×, set → doStep → get (two samples per cycle) {:.0} × and {:.0} × | core {}; C API one sample per cycle {}, two samples {} |",
        ns(pys), ns(pym), r_core, r_core_m, r_capi, r_capi_m, r_capi2, r_capi2_m,
        yes(r_core >= TARGET_NUMPY_RATIO && r_core_m >= TARGET_NUMPY_RATIO),
        yes(r_capi >= TARGET_NUMPY_RATIO && r_capi_m >= TARGET_NUMPY_RATIO),
        yes(r_capi2 >= TARGET_NUMPY_RATIO && r_capi2_m >= TARGET_NUMPY_RATIO)
    );
    let _ = writeln!(
        o,
        "| ≥ 1 000 000 closed-loop steps/s with the Rust master | {:.2} M steps/s (controller FMU + plant FMU, paper configuration; median of runs {:.2} M) | {} |",
        sps / 1e6,
        f(&cl["steps_per_s_median"]) / 1e6,
        yes(sps >= TARGET_CLOSED_LOOP)
    );
    let paper = mem
        .as_array()
        .and_then(|a| a.first())
        .cloned()
        .unwrap_or(Value::Null);
    let _ = writeln!(
        o,
        "| memory per instance reported | paper configuration: {:.1} KiB held after fmi2Instantiate + initialisation (counting allocator), {:.1} KiB RSS growth per instance over {} instances; every window in [Memory per instance](#memory-per-instance) | reported |",
        (f(&paper["instantiate"]["live_bytes"]) + f(&paper["initialise"]["live_bytes"])) / 1024.0,
        f(&paper["rss"]["rss_growth_per_instance_bytes"]) / 1024.0,
        paper["rss"]["instances"]
    );
    let _ = writeln!(
        o,
        "| no heap allocation in fmi2SetReal / fmi2DoStep / fmi2GetReal after initialisation | `benches/tests/no_alloc.rs`: 10 000 cycles in each of three call orders, 10 taps (direct FIR) and 1000 taps (sliding moments), and fmi2SetFMUstate of the instance's own state after the first restore: {} | {} |\n",
        if alloc_ok { "0 allocations" } else { "see target/bench-performance/no_alloc.log" },
        yes(alloc_ok)
    );
}

fn core_table(o: &mut String, d: &Data) {
    let flops = d.json("flops.json");
    let engine = |taps: usize| -> String {
        flops
            .as_array()
            .and_then(|a| a.iter().find(|r| r["taps"] == taps))
            .and_then(|r| r["channels"].as_array().cloned())
            .map(|c| {
                c.iter()
                    .map(|c| {
                        if c["sliding_moments"].as_bool() == Some(true) {
                            format!("sliding moments (k = {})", c["moments"])
                        } else {
                            "direct FIR".into()
                        }
                    })
                    .collect::<Vec<_>>()
                    .join(" / ")
            })
            .unwrap_or_default()
    };
    let _ = writeln!(o, "## 1. The core: `Controller::step`\n");
    let _ = writeln!(o, "The paper's 2x2 controller (examples/linear2x2.toml: iP on y1 with n = 1, iPID on y2 with n = 2, α = 10 I, built-in reference generator), both windows set to taps × Ts (Ts = 0.01 s). Inputs: a fixed table of slow sinusoids plus noise. *At rest*: setpoints held (the generator at rest, the common case); *moving*: setpoints toggled every 1 s, shorter than the 2 s transition, so the generator is always mid-transition (the worst case). Criterion `core_step/{{steady,moving}}/{{taps}}`; best sample (median).\n");
    let _ = writeln!(o, "| taps | estimator (channel 1 / channel 2) | reference at rest | reference moving |\n|---|---|---|---|");
    for taps in TAPS {
        let _ = writeln!(
            o,
            "| {taps} | {} | {} | {} |",
            engine(taps),
            d.both(&format!("core_step/steady/{taps}")),
            d.both(&format!("core_step/moving/{taps}")),
        );
    }
    let _ = writeln!(o);
}

fn capi_table(o: &mut String, d: &Data) {
    let _ = writeln!(o, "## 2. Through the C API\n");
    let _ = writeln!(o, "A small libloading host (benches/src/host.rs) extracts each FMU, loads `binaries/linux64/<id>.so`, calls fmi2Instantiate with `file:///…/resources`, setup / enter / exit initialisation, then per cycle fmi2SetReal(y[1], y[2], setpoint[1], setpoint[2]), fmi2DoStep(t, 0.01) and fmi2GetReal(u[1], u[2]) through function pointers. Controller FMUs for each window are packaged with `target/release/modelfree package` from temporary configurations (bench-prepare). Two call orders:\n");
    let _ = writeln!(o, "* **set → doStep → get** (the order in the issue): u read after the step is the sample at the step's end, taken with the inputs held; when the next inputs arrive the FMU undoes that sample and takes it again (its documented direct-feedthrough semantics), so every cycle computes **two** samples;");
    let _ = writeln!(o, "* **set → get → doStep** (direct feedthrough, the order of python/modelfree_py/closed_loop.py and of the closed-loop benchmark): one sample per cycle.\n");
    let _ = writeln!(o, "Two pass-through FMUs (u = gain·y) on the same harness in the same run give the API floor: the Rust one (fmu/passthrough) on the same generic FMI layer as the controller, and one written in C for the benchmark (benches/c/passthrough.c: instance, state, value-reference, NULL and time checks in the manner of the Reference FMUs, nothing else). `1in1out` sets y and gets u (the issue's floor); `4in2out` moves as many values as the controller cycle (set y, gain, y, gain; get u, u). Best sample (median).\n");
    let _ = writeln!(
        o,
        "| FMU | set → doStep → get | set → get → doStep |\n|---|---|---|"
    );
    for (id, lang) in [("passthrough", "Rust"), ("passthrough_c", "C")] {
        for label in ["1in1out", "4in2out"] {
            let _ = writeln!(
                o,
                "| pass-through ({lang}), {label} | {} | {} |",
                d.both(&format!("c_api/{id}-set-step-get/{label}")),
                d.both(&format!("c_api/{id}-set-get-step/{label}")),
            );
        }
    }
    let f1 = d.floor("set-step-get", "1in1out");
    let f2 = d.floor("set-get-step", "1in1out");
    for (regime, name) in [("steady", "at rest"), ("moving", "moving")] {
        for taps in TAPS {
            let a = d.capi("set-step-get", regime, taps);
            let b = d.capi("set-get-step", regime, taps);
            let _ = writeln!(
                o,
                "| controller, {taps} taps, reference {name} | {} × {:.1} floor | {} × {:.1} floor; core + {} |",
                d.both(&format!("c_api/set-step-get-{regime}/{taps}")),
                a / f1,
                d.both(&format!("c_api/set-get-step-{regime}/{taps}")),
                b / f2,
                ns(b - d.core(regime, taps))
            );
        }
    }
    let _ = writeln!(o, "\n\"× floor\" is the ratio of the best figures to the Rust pass-through `1in1out` cycle in the same order; \"core + …\" is what the FMU adds to `Controller::step` (section 1) in the one-sample order: the layer's checks, the undo record for redoable samples, the sampling-instant logic.\n");
}

fn closed_loop(o: &mut String, d: &Data) {
    let r = d.json("closed_loop_rust.json");
    let p = d.json("closed_loop_fmpy.json");
    let sps = f(&r["steps_per_s_best"]);
    let _ = writeln!(o, "## 3. Closed loop: controller FMU + plant FMU\n");
    let _ = writeln!(o, "controller_linear2x2.fmu (the paper's configuration as shipped, windows 0.1 / 0.08 s = 10 / 8 taps) with linear2x2.fmu (noise 0.01, seed 1), h = 0.01 s, the demo's 20 s scenario (python/modelfree_py/demo.py setpoints) from rest, repeated on fresh instances; only the stepping loops are timed. One step = get y from the plant, set y and setpoints on the controller, get u, set u on the plant, fmi2DoStep both (the order of closed_loop.py). Rust: {} runs of {} scenarios; fmpy: {} scenarios each.\n", r["runs"], r["scenarios_per_run"], p["scenarios"]);
    let _ = writeln!(o, "| master | steps/s, best (median) | µs per step (best) | vs Rust master |\n|---|---|---|---|");
    let _ = writeln!(
        o,
        "| Rust, libloading on both .so (bench-closed-loop) | {:.2} M ({:.2} M) | {:.3} | 1 |",
        sps / 1e6,
        f(&r["steps_per_s_median"]) / 1e6,
        1e6 / sps
    );
    for (key, name) in [
        (
            "minimal_master",
            "fmpy, minimal FMU2Slave loop (value references resolved once)",
        ),
        (
            "project_master",
            "fmpy, `closed_loop.run` (names, also reads F, y_f, dy, ddy, y_ref_used)",
        ),
    ] {
        let s = f(&p[key]["steps_per_s_best"]);
        let _ = writeln!(
            o,
            "| {name} | {:.1} k ({:.1} k) | {:.1} | {:.0} × slower |",
            s / 1e3,
            f(&p[key]["steps_per_s_median"]) / 1e3,
            1e6 / s,
            sps / s
        );
    }
    let pa = f(&r["plant_alone_steps_per_s_best"]);
    let ca = f(&r["controller_alone_steps_per_s_best"]);
    let _ = writeln!(o, "\nOn the Rust master, the plant FMU alone (set u, doStep, get y) runs at {:.2} M steps/s ({}), the controller FMU alone (set, get, doStep, on the recorded closed-loop inputs, the generator moving 2 s out of every 20) at {:.2} M steps/s ({}): together {} per step, against {} measured closed loop.", pa / 1e6, ns(1e9 / pa), ca / 1e6, ns(1e9 / ca), ns(1e9 / pa + 1e9 / ca), ns(1e9 / sps));
    let _ = writeln!(o, "The fmpy masters reproduce the Rust master's trajectory exactly (largest |Δy| = {:.1e}, |Δu| = {:.1e} over the 20 s): the same FMUs compute the same thing, only the master differs. fmpy {}, Python {}.\n", f(&p["minimal_master"]["max_abs_dy_vs_rust"]).max(f(&p["project_master"]["max_abs_dy_vs_rust"])), f(&p["minimal_master"]["max_abs_du_vs_rust"]).max(f(&p["project_master"]["max_abs_du_vs_rust"])), p["fmpy"].as_str().unwrap_or("?"), p["python"].as_str().unwrap_or("?"));
    let _ = writeln!(o, "(The scenario is the demo's 20 s: over longer horizons u2 of this example grows without bound, since G22 = s²/(…) has a double zero at s = 0 and holding y2 needs a ramping u2; the closed loop is not run longer.)\n");
}

fn numpy(o: &mut String, d: &Data) {
    let p = d.json("python.json");
    let _ = writeln!(o, "## 4. The same controller in plain Python with numpy\n");
    let _ = writeln!(o, "benches/python/numpy_ipid.py: what users write today: per channel a ring buffer (stored twice so the window is one slice) and one `np.dot` of the (orders × L) tap matrix with it, F = [y^(n)]ₑ − α u(k−1) − β, u = `np.linalg.solve`(α, y*^(n) − F − β + K_P e + K_I ∫e + K_D ė), the reference from a degree-7 transition per channel. It takes the taps and settings from `bench-trace` and first checks that it produces **the same u** as the Rust controller over {} cycles of the moving regime (largest |Δu|/max(1, |u|) in the table; tolerance {:.0e}), then is timed over {} cycles per regime (best of {} runs; Rust figures: best criterion samples). numpy {}, Python {}.\n", p["rows"][0]["check_cycles"], f(&p["tolerance"]), p["cycles"], p["repeats"], p["numpy"].as_str().unwrap_or("?"), p["python"].as_str().unwrap_or("?"));
    let _ = writeln!(o, "| taps | same u (max rel. Δu) | numpy at rest | Rust core | Rust C API (set → get → doStep) | numpy / core | numpy / C API | numpy moving | numpy / core | numpy / C API |\n|---|---|---|---|---|---|---|---|---|---|");
    for row in p["rows"].as_array().cloned().unwrap_or_default() {
        let taps = row["taps"].as_u64().unwrap_or(0) as usize;
        let (ps, pm) = (f(&row["steady_ns"]), f(&row["moving_ns"]));
        let (cs, cm) = (d.core("steady", taps), d.core("moving", taps));
        let (as_, am) = (
            d.capi("set-get-step", "steady", taps),
            d.capi("set-get-step", "moving", taps),
        );
        let _ = writeln!(
            o,
            "| {taps} | {} ({:.1e}) | {} | {} | {} | {:.0} | {:.0} | {} | {:.0} | {:.0} |",
            if row["same_u"].as_bool() == Some(true) {
                "yes"
            } else {
                "**no**"
            },
            f(&row["max_rel_u_error"]),
            ns(ps),
            ns(cs),
            ns(as_),
            ps / cs,
            ps / as_,
            ns(pm),
            pm / cm,
            pm / am
        );
    }
    let _ = writeln!(o, "\nAt 100 and 1000 taps the Rust controller uses sliding moments and numpy the direct dot product: the u agree to rounding all the same, which also cross-checks the two engines.\n");
}

fn lower_bound(o: &mut String, d: &Data) {
    let flops = d.json("flops.json");
    let rates = d.rates();
    let peak = rates.iter().map(|r| r.2).fold(f64::NAN, f64::max);
    let sse2 = d.rate("sse2");
    let seq = d.rate("dot_sequential");
    let fir = d.rate("fir_apply_core");
    let _ = writeln!(o, "## 5. The floating-point lower bound\n");
    let _ = writeln!(o, "### The machine's floating-point rate\n");
    let _ = writeln!(o, "Criterion group `fma`: register-only loops of independent multiply-add chains (enough chains to hide the latency) with the scalar, SSE2, AVX2 and AVX-512 instructions; a dot product with one running sum (each addition waits for the previous one); and core's direct FIR (`Taps::apply`) on 1000 taps.\n");
    let _ = writeln!(
        o,
        "| loop | multiply-adds per call | best | multiply-adds per ns |\n|---|---|---|---|"
    );
    for (name, n, r) in &rates {
        let _ = writeln!(o, "| {name} | {n:.0} | {} | {r:.2} |", ns(n / r));
    }
    let _ = writeln!(o, "\nAssumed rate of this machine: **{peak:.1} multiply-adds per ns** (the best loop above, {:.1} GFLOP/s counting an FMA as 2 flops). The FMUs are built for the x86-64 baseline, whose best is the SSE2 loop, {sse2:.2} per ns; a single running sum runs at {seq:.2} per ns (one addition latency per tap) and core's FIR at {fir:.2} per ns.\n", 2.0 * peak);
    let _ = writeln!(o, "### Work per cycle\n");
    let _ = writeln!(o, "Counted from the code paths of `Controller::step` and `Estimator::push` (benches/src/flops.rs): per channel and derivative order one multiply-add per tap (direct FIR), or for sliding moments (core/src/estimator/streaming.rs) the binomial shift of two staggered accumulators of k moments (one of which also removes the oldest sample), the k-term evaluation per order with its offset term and the sparse end-tap corrections; then F (m multiply-adds per channel), errors, integrator and v, the LU solve (m(m−1) multiply-adds, m divisions), the anti-windup test, and the reference generator (at rest: 2 operations; moving: Horner on 4 derivatives of a degree-7 polynomial per channel, times the constant falling factorials, scaled by 1/d^k). k is the number of moments the engine fits (one more than the highest polynomial degree of the taps, found by the engine's own acceptance test: a least-squares fit of the interior taps leaving no residual above 1e-12 of the largest tap).\n");
    let _ = writeln!(o, "| taps | regime | multiply-adds | other ops | total ops | lower bound at {peak:.1}/ns | measured core step | × bound | at the baseline SSE2 rate | × |\n|---|---|---|---|---|---|---|---|---|---|");
    for r in flops.as_array().cloned().unwrap_or_default() {
        let taps = r["taps"].as_u64().unwrap_or(0) as usize;
        let regime = r["regime"].as_str().unwrap_or("");
        let ops = f(&r["ops"]);
        let lb = ops / peak;
        let lb2 = ops / sse2;
        let m = d.core(regime, taps);
        let _ = writeln!(
            o,
            "| {taps} | {} | {} | {} | {} | {lb:.1} ns | {} | {:.0} | {lb2:.1} ns | {:.0} |",
            if regime == "steady" {
                "at rest"
            } else {
                "moving"
            },
            r["fma"],
            r["other"],
            r["ops"],
            ns(m),
            m / lb,
            m / lb2
        );
    }
    if let Some(r) = flops.as_array().and_then(|a| {
        a.iter()
            .find(|r| r["taps"] == 100 && r["regime"] == "steady")
    }) {
        let _ = writeln!(o, "\nThe count at 100 taps (reference at rest):\n\n| item | multiply-adds | other |\n|---|---|---|");
        for i in r["items"].as_array().cloned().unwrap_or_default() {
            let _ = writeln!(
                o,
                "| {} | {} | {} |",
                i["what"].as_str().unwrap_or(""),
                i["fma"],
                i["other"]
            );
        }
    }
    let _ = writeln!(o);
}

fn memory(o: &mut String, d: &Data) {
    let m = d.json("memory.json");
    let _ = writeln!(o, "## Memory per instance\n");
    let _ = writeln!(o, "bench-memory links the controller FMU crate as an rlib under a counting global allocator and calls its fmi2* functions in-process; RSS growth is measured in a fresh process with that many instances alive (instantiated and initialised).\n");
    let _ = writeln!(o, "| configuration | fmi2Instantiate time | allocations / bytes allocated by fmi2Instantiate | bytes held after instantiate + initialise | allocations in 1000 cycles | RSS growth per instance |\n|---|---|---|---|---|---|");
    for r in m.as_array().cloned().unwrap_or_default() {
        let held = f(&r["instantiate"]["live_bytes"]) + f(&r["initialise"]["live_bytes"]);
        let rss = if r["rss"].is_null() {
            "not measured (one instance only)".to_string()
        } else {
            format!(
                "{:.1} KiB (over {} instances)",
                f(&r["rss"]["rss_growth_per_instance_bytes"]) / 1024.0,
                r["rss"]["instances"]
            )
        };
        let _ = writeln!(
            o,
            "| {} | {:.3} s | {} / {:.1} KiB | {:.1} KiB | {} | {rss} |",
            r["label"].as_str().unwrap_or(""),
            f(&r["instantiate_s"]),
            r["instantiate"]["allocations"],
            f(&r["instantiate"]["bytes_allocated"]) / 1024.0,
            held / 1024.0,
            r["cycles_1000"]["allocations"],
        );
    }
    let _ = writeln!(o);
}

fn fmu_state_table(o: &mut String, d: &Data) {
    let _ = writeln!(
        o,
        "## FMU state: what a rollback costs
"
    );
    let _ = writeln!(o, "A master that rejects and retries steps, or iterates a coupling, saves the controller's state with fmi2GetFMUstate and puts it back with fmi2SetFMUstate. Criterion group `fmu_state`, on the same harness, after 3·taps + 10 cycles: fmi2GetFMUstate into a state the instance already returned (the blob is rewritten in place), and fmi2SetFMUstate of it. The state holds the layer's fields, the inputs, the controller's dynamic state and tunables, both windows' samples and the undo record, under a checksum. Restoring keeps this instance's taps, moment fit and stability report when the state has the same windows and sample period (otherwise it rebuilds for the saved ones): the saved words are checked in a first pass and copied into the instance in a second, with no allocation after the first restore (benches/tests/no_alloc.rs). fmi2Instantiate (Memory per instance) is the cost of building an instance, for comparison. Best sample (median).\n");
    let _ = writeln!(o, "| taps | fmi2GetFMUstate | fmi2SetFMUstate | fmi2SetFMUstate in control cycles (set → get → doStep) | fmi2Instantiate |\n|---|---|---|---|---|");
    for taps in TAPS {
        let inst = d.instantiate_s(&format!("{taps} taps"));
        let set = d.best(&format!("fmu_state/set/{taps}"));
        let _ = writeln!(
            o,
            "| {taps} | {} | {} | {:.0} | {inst:.3} s |",
            d.both(&format!("fmu_state/get/{taps}")),
            d.both(&format!("fmu_state/set/{taps}")),
            set / d.capi("set-get-step", "steady", taps),
        );
    }
    let _ = writeln!(o);
}

/// The instruction profile of one case, per cycle.
struct Profile {
    case: String,
    total: f64,
    /// (component, inclusive instructions per cycle)
    comps: Vec<(String, f64)>,
}

impl Profile {
    fn get(&self, comp: &str) -> Option<f64> {
        self.comps
            .iter()
            .find(|(n, _)| n.starts_with(comp))
            .map(|c| c.1)
    }
}

/// Instructions in `comp` per cycle for the case named `case` (None without a profile).
fn cg(p: &[Profile], case: &str, comp: &str) -> Option<f64> {
    p.iter().find(|x| x.case == case).and_then(|x| x.get(comp))
}

/// The profiles from callgrind_annotate outputs in OUT/callgrind/*.txt named
/// `{case}-{cycles}.txt`.
fn callgrind(d: &Data) -> Vec<Profile> {
    let dir = d.out.join("callgrind");
    let Ok(rd) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    let components = [
        ("fmi2SetReal", "fmi2SetReal"),
        ("fmi2DoStep", "fmi2DoStep"),
        ("fmi2GetReal", "fmi2GetReal"),
        (
            "ControllerFmu::ensure_sample",
            "ensure_sample (undo record + sample)",
        ),
        (
            "Controller::copy_state_from",
            "Controller::copy_state_from (backup)",
        ),
        ("Controller::save_checkpoint", "Controller::save_checkpoint"),
        ("Controller::rollback", "Controller::rollback"),
        ("Controller::step", "Controller::step"),
        ("Estimator::push", "Estimator::push"),
        ("Controller::compute_u", "compute_u (v, LU solve, clamps)"),
        ("Generator::eval", "Generator::eval"),
        ("pow::pow", "libm pow"),
    ];
    let mut out = Vec::new();
    for p in files {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some((case, cycles)) = stem.rsplit_once('-') else {
            continue;
        };
        let cycles: f64 = cycles.parse().unwrap_or(f64::NAN);
        let body = text(&p).unwrap_or_default();
        let ir = |line: &str| -> Option<f64> {
            let n = line.split_whitespace().next()?;
            n.replace(',', "").parse().ok()
        };
        let total = body
            .lines()
            .find(|l| l.contains("PROGRAM TOTALS"))
            .and_then(ir)
            .unwrap_or(f64::NAN);
        let mut comps = Vec::new();
        for (pat, name) in components {
            let v = body
                .lines()
                .filter(|l| l.contains(pat) && !l.contains("=>"))
                .filter_map(ir)
                .fold(f64::NAN, f64::max);
            if v.is_finite() {
                comps.push((name.to_string(), v / cycles));
            }
        }
        out.push(Profile {
            case: case.to_string(),
            total: total / cycles,
            comps,
        });
    }
    out
}

/// What the measured tree does, read from its sources (the report explains the measured code).
struct Tree {
    /// The FMU copies the whole controller state before each sample (`copy_state_from`).
    fmu_full_copy: bool,
    /// The FMU records a checkpoint and rolls back instead.
    fmu_checkpoint: bool,
}

fn tree() -> Tree {
    let src = text(&workspace_root().join("fmu/controller/src/lib.rs")).unwrap_or_default();
    Tree {
        fmu_full_copy: src.contains("backup.copy_state_from("),
        fmu_checkpoint: src.contains(".rollback("),
    }
}

fn analysis(o: &mut String, d: &Data) {
    let _ = writeln!(o, "## 6. Where the cycle time goes\n");
    let prof = callgrind(d);
    if prof.is_empty() {
        let _ = writeln!(o, "(No instruction profile in this run: `./scripts/bench-performance --callgrind` adds one.)\n");
    } else {
        let _ = writeln!(o, "Instructions per cycle from `valgrind --tool=callgrind`, counted only inside the cycle (`--toggle-collect` on the cycle function of `bench-profile`), on a build with line tables (`scripts/bench-performance --callgrind`); inclusive counts, so a component contains the ones after it that it calls. Hardware counters are not available in this virtual machine (`perf stat` reports cycles and instructions as not supported), hence instruction counts rather than cycles.\n");
        let _ = writeln!(
            o,
            "| case | instructions per cycle | of which (inclusive) |\n|---|---|---|"
        );
        for p in &prof {
            let parts: Vec<String> = p.comps.iter().map(|(n, v)| format!("{n} {v:.0}")).collect();
            let _ = writeln!(o, "| {} | {:.0} | {} |", p.case, p.total, parts.join("; "));
        }
        let _ = writeln!(o);
    }
    let t = tree();
    let about = |case: &str, comp: &str, per: f64, what: &str| -> String {
        cg(&prof, case, comp).map_or(String::new(), |v| {
            format!(
                " The profile counts about {:.0} instructions {what}.",
                v / per
            )
        })
    };
    let flops = d.json("flops.json");
    let ops = |taps: usize, regime: &str| {
        flops
            .as_array()
            .and_then(|a| {
                a.iter()
                    .find(|r| r["taps"] == taps && r["regime"] == regime)
            })
            .map_or(f64::NAN, |r| f(&r["ops"]))
    };
    let peak = d.rates().iter().map(|r| r.2).fold(f64::NAN, f64::max);
    let (c10, c100, c1000) = (
        d.core("steady", 10),
        d.core("steady", 100),
        d.core("steady", 1000),
    );
    let m100 = d.core("moving", 100);
    let (sgs10, sgs100, sgs1000) = (
        d.capi("set-get-step", "steady", 10),
        d.capi("set-get-step", "steady", 100),
        d.capi("set-get-step", "steady", 1000),
    );
    let ssg100 = d.capi("set-step-get", "steady", 100);
    let floor = d.floor("set-get-step", "1in1out");
    let push_now = d.best("parts/estimator_push_core/100");
    let push_proto = d.best("parts/estimator_push_fixed_arrays/100");
    let _ = writeln!(o, "What the measurements say:\n");
    let per_step = cg(&prof, "core 100 taps steady", "Controller::step");
    let _ = writeln!(o, "1. **The core step is bound by the number of instructions, not by floating-point work.** At 100 taps `Controller::step` takes {} for {:.0} floating-point operations, whose time at the machine's peak rate would be {:.1} ns: {:.0} ×. The work per sample is short loops (k ≤ 9 moments, m ≤ 16 channels, 3 orders) with the checks a controller owes its inputs (lengths, finiteness of y, setpoints and time, pending α, bad samples, mode, limits, anti-windup). The step is compiled for each m ≤ 4 and the moment engine for each k, so that these loops have constant trip counts and unroll.{}", ns(c100), ops(100, "steady"), ops(100, "steady") / peak, c100 / (ops(100, "steady") / peak), per_step.map_or(String::new(), |v| format!(" The profile counts about {v:.0} instructions per `Controller::step`, {:.1} per ns at the measured time ({:.1} per cycle at the reported clock, near what a core retires at best): only fewer instructions make it faster.", v / c100, v / c100 / (cpu_mhz().unwrap_or(f64::NAN) / 1e3))));
    if push_proto.is_finite() && push_now.is_finite() {
        let _ = writeln!(o, "   One sliding-moment `Estimator::push` (3 orders, k = 5) takes {}; the prototype with everything a compile-time constant (benches/src/proto.rs `FixedMoments<5>`: no offset, no start-up, three orders fixed) takes {} (see [Pieces of the cycle](#pieces-of-the-cycle-and-prototypes)).{}", ns(push_now), ns(push_proto), about("core 100 taps steady", "Estimator::push", 2.0, "per push (two per cycle)"));
    }
    let gen = m100 - c100;
    if gen > 50.0 {
        let _ = writeln!(o, "2. **The reference generator is expensive while it moves**: {} per cycle at 100 taps against {} at rest (core/src/controller/reference.rs `Generator::eval`).{}", ns(m100), ns(c100), about("core 100 taps moving", "Generator::eval", 2.0, "per `Generator::eval` (two per cycle)"));
    } else {
        let _ = writeln!(o, "2. The reference generator costs little: a cycle with it mid-transition takes {} against {} at rest (100 taps).", ns(m100), ns(c100));
    }
    if t.fmu_full_copy {
        let _ = writeln!(o, "3. **The FMU copies the whole controller state before every sample** (`backup.copy_state_from`): {} at 10 taps, {} at 100, {} at 1000 taps (parts table).", ns(d.best("parts/copy_state_from/10")), ns(d.best("parts/copy_state_from/100")), ns(d.best("parts/copy_state_from/1000")));
    } else if t.fmu_checkpoint {
        let _ = writeln!(o, "3. The FMU records an O(m·k) checkpoint before each sample ({} at 100 taps, parts table) and rolls back to it to redo a sample (fmu/controller/src/lib.rs, `Controller::save_checkpoint` / `rollback`), independent of the window: what the FMU adds to the core step in the one-sample order is {} at 10 taps, {} at 100, {} at 1000.", ns(d.best("parts/save_checkpoint/100")), ns(sgs10 - c10), ns(sgs100 - c100), ns(sgs1000 - c1000));
    }
    let _ = writeln!(o, "4. **In the set → doStep → get order every cycle computes two samples.** The get after fmi2DoStep samples t+h with the inputs held; the next fmi2SetReal changes the inputs, so the next fmi2DoStep undoes that sample and takes it again with the new inputs: two `Controller::step` per cycle ({} against {} in the set → get → doStep order at 100 taps). This is the FMU's documented direct-feedthrough semantics (the u read after a step must reflect the inputs at that instant), not a defect; a master that reads outputs before stepping, as closed_loop.py does, pays one sample.", ns(ssg100), ns(sgs100));
    let set_per_value =
        cg(&prof, "C API 100 taps steady set-get-step", "fmi2SetReal").map(|v| v / 4.0);
    let floor_c = d.floor_c("set-get-step", "1in1out");
    let _ = writeln!(o, "5. **The FMI layer**: the pass-through cycle (one value in, one out) takes {} on the generic Rust layer and {} in plain C: the layer's explicit state table, value-reference table, per-variable set rules and panic containment cost about {} per cycle over a minimal C FMU.{} The controller's cycle moves 4 values in and 2 out; at 100 taps the FMU adds {} to the core step (layer, checkpoint, sampling-instant logic).", ns(floor), ns(floor_c), ns(floor - floor_c), set_per_value.map_or(String::new(), |v| format!(" In the controller's cycle fmi2SetReal costs about {v:.0} instructions per value (state, value reference, set rule, then the model's binding).")), ns(sgs100 - c100));
    let _ = writeln!(o, "6. For the 3 × pass-through target the whole controller cycle would have to fit in {} (Rust floor) or {} (C floor), while `Controller::step` alone takes {} at 100 taps: no FMU overhead removed can reach it; it needs the 2×2 controller's estimators and control law in well under half their time.\n", ns(3.0 * floor), ns(3.0 * floor_c), ns(c100));
    let inst = d.instantiate_s("1000 taps");
    let _ = writeln!(o, "Not per cycle: fmi2Instantiate takes {inst:.2} s at 1000 taps (see Memory per instance): the taps, their moment correction and polynomial fit, and the stability report are computed at instantiation.\n");
}

fn parts_table(o: &mut String, d: &Data) {
    let _ = writeln!(o, "### Pieces of the cycle, and prototypes\n");
    let _ = writeln!(o, "Criterion group `parts`: `Controller::copy_state_from` (a full copy of the dynamic state) beside `Controller::save_checkpoint` (the undo record the FMU keeps to redo a sample), one sliding-moment `Estimator::push` (channel 2 at 100 taps: three orders, k = 5) beside the same work with everything a compile-time constant (benches/src/proto.rs `FixedMoments<5>`: finiteness check, doubled ring buffer, two-accumulator update with the removal once per moment, evaluation of three orders, six end-tap corrections, but no offset and no start-up; a unit test checks its moments against a direct sum), and the reference generator's evaluation mid-transition beside one with 1/d^k and the falling factorials precomputed (`CachedGenerator`, checked against core's to 1e-12). Best sample (median).\n");
    let _ = writeln!(o, "| piece | now | prototype |\n|---|---|---|");
    for taps in TAPS {
        let _ = writeln!(
            o,
            "| `Controller::copy_state_from` (full copy of the dynamic state), {taps} taps | {} | |",
            d.both(&format!("parts/copy_state_from/{taps}"))
        );
    }
    for taps in TAPS {
        let _ = writeln!(
            o,
            "| `Controller::save_checkpoint` (what the FMU records before each sample), {taps} taps | {} | |",
            d.both(&format!("parts/save_checkpoint/{taps}"))
        );
    }
    let _ = writeln!(
        o,
        "| one `Estimator::push`, sliding moments, 3 orders, k = 5 | {} | {} |",
        d.both("parts/estimator_push_core/100"),
        d.both("parts/estimator_push_fixed_arrays/100")
    );
    let _ = writeln!(
        o,
        "| `Generator::eval` mid-transition | {} | {} |\n",
        d.both("parts/generator_eval_core"),
        d.both("parts/generator_eval_cached")
    );
}

fn recommendations(o: &mut String, d: &Data) {
    let t = tree();
    let prof = callgrind(d);
    let _ = writeln!(o, "## 7. What is left (not done)\n");
    let mut n = 0;
    let mut item = |o: &mut String, s: String| {
        n += 1;
        let _ = writeln!(o, "{n}. {s}");
    };
    if t.fmu_checkpoint {
        item(o, format!("core/src/controller/mod.rs: the undo record ({} per sample at 100 taps) could go if the small dynamic state (per channel: integrator, u, F, estimates, references; per estimator: the two accumulators) lived twice, the sample writing the spare copy and fmi2DoStep swapping them: a redo would rewrite the spare copy, nothing would be copied.", ns(d.best("parts/save_checkpoint/100"))));
    }
    item(o, "Set → doStep → get: the provisional sample at t+h and its redo differ only by the newest inputs, and everything up to the limits is affine in them (the moment update adds x_new^p (y - offset), the estimates are linear in the moments). A redo could add the difference instead of rolling back and running the step again; not done, because the result would then depend on the call order at the level of rounding.".into());
    let push_now = d.best("parts/estimator_push_core/100");
    let push_proto = d.best("parts/estimator_push_fixed_arrays/100");
    if push_now > 1.3 * push_proto {
        item(o, format!("core/src/estimator/streaming.rs `Estimator::push`: {} → {} per push in the fully fixed prototype; what remains is the generality the prototype lacks (offset per accumulator, start-up, a run-time number of orders).", ns(push_now), ns(push_proto)));
    }
    if let Some(cu) = cg(&prof, "core 10 taps steady", "compute_u") {
        item(o, format!("core/src/controller/mod.rs `compute_u`: about {cu:.0} instructions per cycle for a 2 × 2 system (v, the LU solve written out for m = 2, rate and range limits); applying the stored α⁻¹ as a matrix-vector product would save a few tens but change the rounding of u."));
    }
    let inst = d.instantiate_s("1000 taps");
    if inst > 0.02 {
        item(o, format!("core/src/controller/stability.rs (fmi2Instantiate, {inst:.2} s at 1000 taps; no longer paid by fmi2SetFMUstate): `max_gain_ratio` evaluates the loop gain on 8·L frequencies, each an L-term polynomial (four interleaved Horner chains), i.e. O(L²) per channel, then finds each phase crossing by regula falsi (Illinois). The grid is one FFT of the zero-padded taps (O(N log N)); not done, the sweep being a few tens of ms at 1000 taps."));
    }
    item(o, "The FMUs are built for the x86-64 baseline (SSE2, no FMA) so that one binary runs on every 64-bit PC; a build for x86-64-v3 (AVX2, FMA), or run-time dispatch between the two, would shorten the multiply-add chains of the moment update.".into());
    item(o, "Hosts and documentation: reading outputs before fmi2DoStep (set → get → doStep, as closed_loop.py does) costs one sample per cycle, set → doStep → get two (README, timing).".into());
    let _ = writeln!(o);
}

fn main() {
    let report = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("reports/performance/README.md"));
    let d = Data {
        crit: criterion_estimates(&workspace_root().join("target/criterion")),
        out: out_dir(),
    };
    let mut o = String::new();
    let _ = writeln!(o, "# Performance: the model-free controller, measured\n");
    let _ = writeln!(o, "Generated by `./scripts/bench-performance` (benches/, crate `modelfree-bench`; about four minutes on this machine after the first build; `--callgrind` adds the instruction profile, about two minutes more). Every number below comes from that one run.\n");
    machine(&mut o, &d);
    targets(&mut o, &d);
    core_table(&mut o, &d);
    capi_table(&mut o, &d);
    closed_loop(&mut o, &d);
    numpy(&mut o, &d);
    lower_bound(&mut o, &d);
    memory(&mut o, &d);
    fmu_state_table(&mut o, &d);
    analysis(&mut o, &d);
    parts_table(&mut o, &d);
    recommendations(&mut o, &d);
    if let Some(dir) = report.parent() {
        std::fs::create_dir_all(dir).expect("create the report directory");
    }
    std::fs::write(&report, o).unwrap_or_else(|e| panic!("{}: {e}", report.display()));
    println!("wrote {}", report.display());
}
