//! Write the tables of reports/performance/ from one `scripts/bench-performance` run: criterion's
//! estimates (MODELFREE_BENCH_CRITERION, default target/criterion) and the JSON/text files the
//! other steps leave in OUT (MODELFREE_BENCH_OUT, default target/bench-performance).
//!
//! Each table is written as TABLES_DIR/<name>.md (Markdown) and <name>.csv (the same cells). The
//! analysis is the hand-written reports/performance/README.md, which quotes them. The tables of
//! an earlier run are removed first, and a table whose measurements this run lacks (`profile`
//! without `--callgrind`) is not written.
//!
//! Adding a table: a function `fn(&Data) -> Option<Table>` and its line in [`TABLES`].
//!
//! Usage: bench-report [TABLES_DIR]   (default reports/performance/tables)

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use modelfree_bench::results::{criterion_estimates, load, Estimate};
use modelfree_bench::setup::TAPS;
use modelfree_bench::{out_dir, workspace_root};
use serde_json::Value;

/// One control cycle of the 2x2 controller at 100 taps through the C API (ns).
const TARGET_CYCLE_NS: f64 = 500.0;
/// The controller cycle within this many pass-through cycles.
const TARGET_FLOOR_RATIO: f64 = 3.0;
/// At least this many times faster than the numpy version.
const TARGET_NUMPY_RATIO: f64 = 100.0;
/// Closed-loop steps per second with the Rust master.
const TARGET_CLOSED_LOOP: f64 = 1e6;

/// What makes a table from one run's measurements (None: the run lacks them).
type MakeTable = fn(&Data) -> Option<Table>;

/// Every table: (file name, what makes it).
const TABLES: &[(&str, MakeTable)] = &[
    ("machine", machine),
    ("targets", targets),
    ("core_step", core_step),
    ("c_api", c_api),
    ("closed_loop", closed_loop),
    ("closed_loop_details", closed_loop_details),
    ("numpy", numpy),
    ("numpy_details", numpy_details),
    ("fma_rate", fma_rate),
    ("flops", flops),
    ("flops_items", flops_items),
    ("memory", memory),
    ("fmu_state", fmu_state),
    ("parts", parts),
    ("profile", profile),
];

/// A table: a header and rows of cells (text as the report shows it).
struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with the columns of `head`, written "column 1 | column 2 | ...".
    fn new(head: &str) -> Self {
        Table {
            head: head.split(" | ").map(str::to_string).collect(),
            rows: Vec::new(),
        }
    }

    /// A two-column table of named values.
    fn pairs(head: &str, rows: impl IntoIterator<Item = (&'static str, String)>) -> Self {
        let mut t = Table::new(head);
        for (name, value) in rows {
            t.row([name.to_string(), value]);
        }
        t
    }

    fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) {
        let row: Vec<String> = cells.into_iter().map(Into::into).collect();
        assert_eq!(
            row.len(),
            self.head.len(),
            "row {row:?} of a table with columns {:?}",
            self.head
        );
        self.rows.push(row);
    }

    fn markdown(&self) -> String {
        let line = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        let mut o = line(&self.head);
        o += &format!("|{}\n", "---|".repeat(self.head.len()));
        for r in &self.rows {
            o += &line(r);
        }
        o
    }

    fn csv(&self) -> std::io::Result<Vec<u8>> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&self.head)?;
        for r in &self.rows {
            w.write_record(r)?;
        }
        w.into_inner().map_err(|e| e.into_error())
    }
}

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
        "yes"
    } else {
        "no"
    }
}

fn text(path: &Path) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The measurements of one run.
struct Data {
    crit: BTreeMap<String, Estimate>,
    out: PathBuf,
}

impl Data {
    /// Whether the run has any criterion benchmark of `group`.
    fn has(&self, group: &str) -> bool {
        let prefix = format!("{group}/");
        self.crit.keys().any(|k| k.starts_with(&prefix))
    }
    /// Best sample (ns per iteration) of a criterion benchmark.
    fn best(&self, id: &str) -> f64 {
        self.crit.get(id).map_or(f64::NAN, |e| e.best)
    }
    /// Median (ns per iteration) of a criterion benchmark.
    fn median(&self, id: &str) -> f64 {
        self.crit.get(id).map_or(f64::NAN, |e| e.median)
    }
    /// A JSON file of OUT (None if this run has none).
    fn json(&self, name: &str) -> Option<Value> {
        load(&self.out.join(name))
    }
    /// fmi2Instantiate time (s) of a bench-memory configuration ("paper", "1000 taps", ...).
    fn instantiate_s(&self, label: &str) -> f64 {
        self.json("memory.json")
            .and_then(|m| m.as_array()?.iter().find(|r| r["label"] == label).cloned())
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
    /// "best (median)" of a criterion benchmark.
    fn both(&self, id: &str) -> String {
        format!("{} ({})", ns(self.best(id)), ns(self.median(id)))
    }
    /// (name, multiply-adds per call, measured rate in FMA/ns) of the fma group.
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
}

fn machine(d: &Data) -> Option<Table> {
    let cpuinfo = text(Path::new("/proc/cpuinfo")).unwrap_or_default();
    let field = |name: &str| {
        cpuinfo
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    };
    let model = field("model name").unwrap_or_else(|| "unknown".into());
    let mhz = field("cpu MHz").unwrap_or_else(|| "?".into());
    let flags = field("flags").unwrap_or_default();
    let has = |f: &str| flags.split_whitespace().any(|x| x == f);
    let nproc = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = text(Path::new("/proc/sys/kernel/osrelease")).unwrap_or_default();
    let rustc = std::process::Command::new("rustc")
        .arg("-V")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    // The tree state recorded by scripts/bench-performance when it built everything.
    let tree_txt = text(&d.out.join("tree.txt")).unwrap_or_default();
    let mut tree_lines = tree_txt.lines();
    let head = tree_lines.next().unwrap_or("unknown").to_string();
    let dirty: Vec<String> = tree_lines
        .map(|l| l.get(3..).unwrap_or("").to_string())
        .filter(|l| !l.is_empty())
        .collect();
    let load = |name: &str| {
        text(&d.out.join(name))
            .unwrap_or_default()
            .split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let isa: Vec<&str> = ["sse2", "avx2", "fma", "avx512f"]
        .into_iter()
        .filter(|f| has(f))
        .collect();
    let cpu = format!(
        "{model} ({mhz} MHz reported{})",
        if has("hypervisor") {
            ", virtual machine"
        } else {
            ""
        }
    );
    let mut code = format!("commit `{}`", head.chars().take(100).collect::<String>());
    if !dirty.is_empty() {
        code += &format!(", with uncommitted changes in {}", dirty.join(", "));
    }
    let loads = format!(
        "{} / {}",
        load("loadavg_start.txt"),
        load("loadavg_end.txt")
    );
    Some(Table::pairs(
        "item | value",
        [
            ("CPU", cpu),
            ("nproc", nproc.to_string()),
            ("vector ISA of the CPU", isa.join(", ")),
            ("kernel", kernel.trim().to_string()),
            ("compiler", rustc),
            ("code measured", code),
            ("load average (1, 5, 15 min) at start / end", loads),
        ],
    ))
}

fn targets(d: &Data) -> Option<Table> {
    let mut t = Table::new("target | case | measured | met");
    let mut add = |target: &str, case: String, measured: String, ok: bool| {
        t.row([target.into(), case, measured, yes(ok).to_string()]);
    };
    const ORDERS: [(&str, &str); 2] = [
        ("set → get → doStep", "set-get-step"),
        ("set → doStep → get", "set-step-get"),
    ];
    let c_api = if d.has("c_api") { &ORDERS[..] } else { &[] };
    for &(order, pattern) in c_api {
        for (regime, name) in [("steady", "at rest"), ("moving", "moving")] {
            let v = d.capi(pattern, regime, 100);
            let case = format!("{order}, reference {name}");
            add(
                "C API cycle at 100 taps ≤ 0.5 µs",
                case,
                ns(v),
                v <= TARGET_CYCLE_NS,
            );
        }
    }
    for (name, id, label) in [
        ("Rust pass-through 1in1out", "passthrough", "1in1out"),
        ("C pass-through 1in1out", "passthrough_c", "1in1out"),
        ("Rust pass-through 4in2out", "passthrough", "4in2out"),
    ] {
        for &(order, pattern) in c_api {
            let floor = d.best(&format!("c_api/{id}-{pattern}/{label}"));
            let r = d.capi(pattern, "steady", 100) / floor;
            let case = format!("{order}, at rest, against the {name} ({})", ns(floor));
            add(
                "≤ 3 × the pass-through cycle",
                case,
                format!("{r:.1} ×"),
                r <= TARGET_FLOOR_RATIO,
            );
        }
    }
    let py = d.json("python.json").unwrap_or(Value::Null);
    let py100 = py["rows"]
        .as_array()
        .and_then(|r| r.iter().find(|x| x["taps"] == 100));
    if let Some(row) = py100 {
        let (pys, pym) = (f(&row["steady_ns"]), f(&row["moving_ns"]));
        for (name, regime, numpy, rust) in [
            ("`Controller::step`", "at rest", pys, d.core("steady", 100)),
            ("`Controller::step`", "moving", pym, d.core("moving", 100)),
            (
                "C API, one sample per cycle (set → get → doStep)",
                "at rest",
                pys,
                d.capi("set-get-step", "steady", 100),
            ),
            (
                "C API, one sample per cycle (set → get → doStep)",
                "moving",
                pym,
                d.capi("set-get-step", "moving", 100),
            ),
            (
                "C API, two samples per cycle (set → doStep → get)",
                "at rest",
                pys,
                d.capi("set-step-get", "steady", 100),
            ),
            (
                "C API, two samples per cycle (set → doStep → get)",
                "moving",
                pym,
                d.capi("set-step-get", "moving", 100),
            ),
        ] {
            let r = numpy / rust;
            let case = format!(
                "{name}, 100 taps, reference {regime}: numpy {} / {}",
                ns(numpy),
                ns(rust)
            );
            add(
                "≥ 100 × faster than numpy",
                case,
                format!("{r:.0} ×"),
                r >= TARGET_NUMPY_RATIO,
            );
        }
    }
    if let Some(cl) = d.json("closed_loop_rust.json") {
        let sps = f(&cl["steps_per_s_best"]);
        let case = "Rust master, controller FMU + plant FMU, best run".to_string();
        let measured = format!("{:.2} M steps/s", sps / 1e6);
        add(
            "≥ 1 M closed-loop steps/s",
            case,
            measured,
            sps >= TARGET_CLOSED_LOOP,
        );
    }
    if let Some(log) = text(&d.out.join("no_alloc.log")) {
        let ok = log.contains("test result: ok") && !log.contains("FAILED");
        let case = "tools/benches/tests/no_alloc.rs".to_string();
        let measured = if ok {
            "0 allocations"
        } else {
            "failed: see no_alloc.log"
        };
        add(
            "no allocation in set / doStep / get",
            case,
            measured.into(),
            ok,
        );
    }
    (!t.rows.is_empty()).then_some(t)
}

fn core_step(d: &Data) -> Option<Table> {
    if !d.has("core_step") {
        return None;
    }
    let flops = d.json("flops.json").unwrap_or(Value::Null);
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
    let mut t = Table::new(
        "taps | estimator (channel 1 / channel 2) | reference at rest | reference moving",
    );
    for taps in TAPS {
        t.row([
            taps.to_string(),
            engine(taps),
            d.both(&format!("core_step/steady/{taps}")),
            d.both(&format!("core_step/moving/{taps}")),
        ]);
    }
    Some(t)
}

fn c_api(d: &Data) -> Option<Table> {
    if !d.has("c_api") {
        return None;
    }
    let mut t = Table::new("FMU | set → doStep → get | set → get → doStep");
    for (id, lang) in [("passthrough", "Rust"), ("passthrough_c", "C")] {
        for label in ["1in1out", "4in2out"] {
            t.row([
                format!("pass-through ({lang}), {label}"),
                d.both(&format!("c_api/{id}-set-step-get/{label}")),
                d.both(&format!("c_api/{id}-set-get-step/{label}")),
            ]);
        }
    }
    let f1 = d.floor("set-step-get", "1in1out");
    let f2 = d.floor("set-get-step", "1in1out");
    for (regime, name) in [("steady", "at rest"), ("moving", "moving")] {
        for taps in TAPS {
            let a = d.capi("set-step-get", regime, taps);
            let b = d.capi("set-get-step", regime, taps);
            t.row([
                format!("controller, {taps} taps, reference {name}"),
                format!(
                    "{} × {:.1} floor",
                    d.both(&format!("c_api/set-step-get-{regime}/{taps}")),
                    a / f1
                ),
                format!(
                    "{} × {:.1} floor; core + {}",
                    d.both(&format!("c_api/set-get-step-{regime}/{taps}")),
                    b / f2,
                    ns(b - d.core(regime, taps))
                ),
            ]);
        }
    }
    Some(t)
}

const FMPY_MASTERS: [(&str, &str); 2] = [
    (
        "minimal_master",
        "fmpy, minimal FMU2Slave loop (value references resolved once)",
    ),
    (
        "project_master",
        "fmpy, `closed_loop.run` (names, also reads F, y_f, dy, ddy, y_ref_used)",
    ),
];

fn closed_loop(d: &Data) -> Option<Table> {
    let r = d.json("closed_loop_rust.json")?;
    let p = d.json("closed_loop_fmpy.json").unwrap_or(Value::Null);
    let sps = f(&r["steps_per_s_best"]);
    let mut t = Table::new("master | steps/s, best (median) | µs per step (best) | vs Rust master");
    t.row([
        "Rust, libloading on both .so (bench-closed-loop)".into(),
        format!(
            "{:.2} M ({:.2} M)",
            sps / 1e6,
            f(&r["steps_per_s_median"]) / 1e6
        ),
        format!("{:.3}", 1e6 / sps),
        "1".into(),
    ]);
    for (key, name) in FMPY_MASTERS {
        let s = f(&p[key]["steps_per_s_best"]);
        t.row([
            name.into(),
            format!(
                "{:.1} k ({:.1} k)",
                s / 1e3,
                f(&p[key]["steps_per_s_median"]) / 1e3
            ),
            format!("{:.1}", 1e6 / s),
            format!("{:.0} × slower", sps / s),
        ]);
    }
    Some(t)
}

fn closed_loop_details(d: &Data) -> Option<Table> {
    let r = d.json("closed_loop_rust.json")?;
    let p = d.json("closed_loop_fmpy.json").unwrap_or(Value::Null);
    let (sps, pa, ca) = (
        f(&r["steps_per_s_best"]),
        f(&r["plant_alone_steps_per_s_best"]),
        f(&r["controller_alone_steps_per_s_best"]),
    );
    let worst = |field: &str| {
        FMPY_MASTERS
            .iter()
            .map(|(k, _)| f(&p[*k][field]))
            .fold(f64::NAN, f64::max)
    };
    let version = |k: &str| p[k].as_str().unwrap_or("?").to_string();
    let rate = |x: f64| format!("{:.2} M steps/s ({})", x / 1e6, ns(1e9 / x));
    Some(Table::pairs(
        "quantity | value",
        [
            ("Rust master: runs × scenarios per run", format!("{} × {}", r["runs"], r["scenarios_per_run"])),
            ("fmpy masters: scenarios each", p["scenarios"].to_string()),
            ("plant FMU alone (set u, doStep, get y), Rust master, best", rate(pa)),
            ("controller FMU alone (set, get, doStep on the recorded closed-loop inputs), Rust master, best", rate(ca)),
            ("plant alone + controller alone, per step", ns(1e9 / pa + 1e9 / ca)),
            ("closed loop, per step (best)", ns(1e9 / sps)),
            ("fmpy masters vs Rust master: largest |Δy| over the 20 s", format!("{:.1e}", worst("max_abs_dy_vs_rust"))),
            ("fmpy masters vs Rust master: largest |Δu| over the 20 s", format!("{:.1e}", worst("max_abs_du_vs_rust"))),
            ("fmpy", version("fmpy")),
            ("Python", version("python")),
        ],
    ))
}

fn numpy(d: &Data) -> Option<Table> {
    let p = d.json("python.json")?;
    let mut t = Table::new("taps | same u (max rel. Δu) | numpy at rest | Rust core | Rust C API (set → get → doStep) | numpy / core | numpy / C API | numpy moving | numpy / core | numpy / C API");
    for row in p["rows"].as_array().cloned().unwrap_or_default() {
        let taps = row["taps"].as_u64().unwrap_or(0) as usize;
        let (ps, pm) = (f(&row["steady_ns"]), f(&row["moving_ns"]));
        let (cs, cm) = (d.core("steady", taps), d.core("moving", taps));
        let (as_, am) = (
            d.capi("set-get-step", "steady", taps),
            d.capi("set-get-step", "moving", taps),
        );
        let same = if row["same_u"].as_bool() == Some(true) {
            "yes"
        } else {
            "**no**"
        };
        t.row([
            taps.to_string(),
            format!("{same} ({:.1e})", f(&row["max_rel_u_error"])),
            ns(ps),
            ns(cs),
            ns(as_),
            format!("{:.0}", ps / cs),
            format!("{:.0}", ps / as_),
            ns(pm),
            format!("{:.0}", pm / cm),
            format!("{:.0}", pm / am),
        ]);
    }
    Some(t)
}

fn numpy_details(d: &Data) -> Option<Table> {
    let p = d.json("python.json")?;
    let version = |k: &str| p[k].as_str().unwrap_or("?").to_string();
    Some(Table::pairs(
        "quantity | value",
        [
            (
                "cycles of the moving regime checked against the Rust controller's u",
                p["rows"][0]["check_cycles"].to_string(),
            ),
            (
                "tolerance on |Δu|/max(1, |u|)",
                format!("{:.0e}", f(&p["tolerance"])),
            ),
            ("cycles timed per regime", p["cycles"].to_string()),
            ("runs (the best is kept)", p["repeats"].to_string()),
            ("numpy", version("numpy")),
            ("Python", version("python")),
        ],
    ))
}

fn fma_rate(d: &Data) -> Option<Table> {
    if !d.has("fma") {
        return None;
    }
    let mut t = Table::new("loop | multiply-adds per call | best | multiply-adds per ns");
    for (name, n, r) in d.rates() {
        t.row([name, format!("{n:.0}"), ns(n / r), format!("{r:.2}")]);
    }
    Some(t)
}

fn flops(d: &Data) -> Option<Table> {
    let flops = d.json("flops.json")?;
    let peak = d.rates().iter().map(|r| r.2).fold(f64::NAN, f64::max);
    let sse2 = d
        .rates()
        .iter()
        .find(|(n, _, _)| n.starts_with("sse2"))
        .map_or(f64::NAN, |r| r.2);
    let mut t = Table::new(&format!("taps | regime | multiply-adds | other ops | total ops | lower bound at {peak:.1}/ns | measured core step | × bound | at the baseline SSE2 rate | ×"));
    for r in flops.as_array().cloned().unwrap_or_default() {
        let taps = r["taps"].as_u64().unwrap_or(0) as usize;
        let regime = r["regime"].as_str().unwrap_or("");
        let ops = f(&r["ops"]);
        let (lb, lb2) = (ops / peak, ops / sse2);
        let m = d.core(regime, taps);
        t.row([
            taps.to_string(),
            if regime == "steady" {
                "at rest"
            } else {
                "moving"
            }
            .to_string(),
            r["fma"].to_string(),
            r["other"].to_string(),
            r["ops"].to_string(),
            format!("{lb:.1} ns"),
            ns(m),
            format!("{:.0}", m / lb),
            format!("{lb2:.1} ns"),
            format!("{:.0}", m / lb2),
        ]);
    }
    Some(t)
}

fn flops_items(d: &Data) -> Option<Table> {
    let flops = d.json("flops.json")?;
    let r = flops
        .as_array()?
        .iter()
        .find(|r| r["taps"] == 100 && r["regime"] == "steady")?
        .clone();
    let mut t = Table::new("item (100 taps, reference at rest) | multiply-adds | other");
    for i in r["items"].as_array().cloned().unwrap_or_default() {
        t.row([
            i["what"].as_str().unwrap_or("").to_string(),
            i["fma"].to_string(),
            i["other"].to_string(),
        ]);
    }
    Some(t)
}

fn memory(d: &Data) -> Option<Table> {
    let m = d.json("memory.json")?;
    let mut t = Table::new("configuration | fmi2Instantiate time | allocations / bytes allocated by fmi2Instantiate | bytes held after instantiate + initialise | allocations in 1000 cycles | RSS growth per instance");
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
        t.row([
            r["label"].as_str().unwrap_or("").to_string(),
            format!("{:.3} s", f(&r["instantiate_s"])),
            format!(
                "{} / {:.1} KiB",
                r["instantiate"]["allocations"],
                f(&r["instantiate"]["bytes_allocated"]) / 1024.0
            ),
            format!("{:.1} KiB", held / 1024.0),
            r["cycles_1000"]["allocations"].to_string(),
            rss,
        ]);
    }
    Some(t)
}

fn fmu_state(d: &Data) -> Option<Table> {
    if !d.has("fmu_state") {
        return None;
    }
    let mut t = Table::new("taps | fmi2GetFMUstate | fmi2SetFMUstate | fmi2SetFMUstate in control cycles (set → get → doStep) | fmi2Instantiate");
    for taps in TAPS {
        let set = d.best(&format!("fmu_state/set/{taps}"));
        t.row([
            taps.to_string(),
            d.both(&format!("fmu_state/get/{taps}")),
            d.both(&format!("fmu_state/set/{taps}")),
            format!("{:.0}", set / d.capi("set-get-step", "steady", taps)),
            format!("{:.3} s", d.instantiate_s(&format!("{taps} taps"))),
        ]);
    }
    Some(t)
}

fn parts(d: &Data) -> Option<Table> {
    if !d.has("parts") {
        return None;
    }
    let mut t = Table::new("piece | now | prototype");
    for taps in TAPS {
        t.row([
            format!("`Controller::undo` (check and copy back the part of the state a sample overwrites: what the FMU does to redo a sample), {taps} taps"),
            d.both(&format!("parts/undo/{taps}")),
            String::new(),
        ]);
    }
    t.row([
        "one `Estimator::push`, sliding moments, 3 orders, k = 5".into(),
        d.both("parts/estimator_push_core/100"),
        d.both("parts/estimator_push_fixed_arrays/100"),
    ]);
    t.row([
        "`Transition::eval` mid-transition".into(),
        d.both("parts/generator_eval_core"),
        d.both("parts/generator_eval_cached"),
    ]);
    Some(t)
}

fn profile(d: &Data) -> Option<Table> {
    let prof = callgrind(d);
    if prof.is_empty() {
        return None;
    }
    let mut t = Table::new("case | instructions per cycle | of which (inclusive)");
    for p in &prof {
        let parts: Vec<String> = p.comps.iter().map(|(n, v)| format!("{n} {v:.0}")).collect();
        t.row([p.case.clone(), format!("{:.0}", p.total), parts.join("; ")]);
    }
    Some(t)
}

/// The instruction profile of one case, per cycle.
struct Profile {
    case: String,
    total: f64,
    /// (component, inclusive instructions per cycle)
    comps: Vec<(String, f64)>,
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
            "Controller::step_undoable",
            "step_undoable (undo record + step)",
        ),
        ("Controller::undo", "Controller::undo (for a redo)"),
        ("Controller::step", "Controller::step"),
        ("Estimator::push", "Estimator::push"),
        ("Controller::compute_u", "compute_u (v, LU solve, clamps)"),
        ("Transition::eval", "Transition::eval"),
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

/// Writes the performance tables (Markdown and CSV) from the measurements of a run.
#[derive(clap::Parser)]
#[command(about)]
struct Args {
    /// Folder of the tables (default: reports/performance/tables).
    dir: Option<PathBuf>,
}

fn main() {
    let dir = <Args as clap::Parser>::parse()
        .dir
        .unwrap_or_else(|| workspace_root().join("reports/performance/tables"));
    let criterion = std::env::var_os("MODELFREE_BENCH_CRITERION")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target/criterion"));
    let d = Data {
        crit: criterion_estimates(&criterion),
        out: out_dir(),
    };
    let fail = |what: &str, path: &Path, e: std::io::Error| -> ! {
        eprintln!("bench-report: {what} {}: {e}", path.display());
        std::process::exit(1)
    };
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| fail("cannot create", &dir, e));
    // The tables of an earlier run go: a table this run cannot make must not survive from it.
    for e in std::fs::read_dir(&dir)
        .unwrap_or_else(|e| fail("cannot read", &dir, e))
        .flatten()
    {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "md" || x == "csv") {
            std::fs::remove_file(&p).unwrap_or_else(|e| fail("cannot remove", &p, e));
        }
    }
    let mut written = Vec::new();
    for (name, make) in TABLES {
        let Some(table) = make(&d) else {
            continue;
        };
        let md = dir.join(format!("{name}.md"));
        std::fs::write(&md, table.markdown()).unwrap_or_else(|e| fail("cannot write", &md, e));
        let csv = dir.join(format!("{name}.csv"));
        let bytes = table
            .csv()
            .unwrap_or_else(|e| fail("cannot format", &csv, e));
        std::fs::write(&csv, bytes).unwrap_or_else(|e| fail("cannot write", &csv, e));
        written.push(*name);
    }
    println!(
        "wrote {} tables to {}: {}",
        written.len(),
        dir.display(),
        written.join(", ")
    );
}
