#!/usr/bin/env python3
"""Write cost.md from the criterion results of core/benches/estimator.rs.

Run by scripts/bench-estimator after `cargo bench -p modelfree-core --bench estimator`; reads
target/criterion/push_orders0..=*/{direct,moments}/<taps>/new/{estimates,benchmark}.json.
"""
import json
import os
import pathlib
import platform
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CRIT = ROOT / "target" / "criterion"
BIN = ROOT / "target" / "release" / "examples" / "estimate"
TAPS = (10, 100, 1000, 10000)
ORDERS = (1, 2)
ENGINES = ("direct", "moments")
TS = 1e-3


def load(order, engine, taps):
    d = CRIT / f"push_orders0..={order}" / engine / str(taps) / "new"
    try:
        est = json.loads((d / "estimates.json").read_text())
        bench = json.loads((d / "benchmark.json").read_text())
        sample = json.loads((d / "sample.json").read_text())
    except FileNotFoundError:
        return None
    per = bench["throughput"]["Elements"]
    m = est["median"]
    fastest = min(t / i for t, i in zip(sample["times"], sample["iters"]))
    return dict(mean=m["point_estimate"] / per, lo=m["confidence_interval"]["lower_bound"] / per,
                hi=m["confidence_interval"]["upper_bound"] / per, min=fastest / per)


def auto_choice(order, taps):
    spec = f"{order},{order},0,min,{taps * TS!r},{order},all,auto"
    r = subprocess.run([str(BIN), "--info", spec], capture_output=True, text=True)
    if r.returncode != 0:
        return "?"
    return "moments" if r.stdout.split()[2] == "true" else "direct"


def loadavg():
    try:
        return ", ".join(pathlib.Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def min_moment_taps(order):
    for taps in range(2, 200):
        spec = f"{order},{order},0,min,{taps * TS!r},{order},all,moments"
        if subprocess.run([str(BIN), "--info", spec], capture_output=True).returncode == 0:
            return taps
    return None


def refusal(order, taps):
    spec = f"{order},{order},0,min,{taps * TS!r},{order},all,moments"
    r = subprocess.run([str(BIN), "--info", spec], capture_output=True, text=True)
    return r.stderr.strip().split(": ", 2)[-1] if r.returncode else "accepted"


def cpu_model():
    model, flags = platform.processor() or "unknown", []
    for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            model = line.split(":", 1)[1].strip()
        if line.startswith("flags") and not flags:
            have = set(line.split(":", 1)[1].split())
            flags = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in have]
    return f"{model} (/proc/cpuinfo model name; SIMD flags: {' '.join(flags) or 'none listed'})"


def main():
    cmd = sys.argv[1] if len(sys.argv) > 1 else "cargo bench -p modelfree-core --bench estimator"
    load_before = sys.argv[2] if len(sys.argv) > 2 else "not recorded"
    rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    res = {(o, e, n): load(o, e, n) for o in ORDERS for e in ENGINES for n in TAPS}
    if all(v is None for v in res.values()):
        sys.exit(f"no criterion results under {CRIT}")
    L = []
    add = L.append
    add("# Cost of `Estimator::push`")
    add("")
    add("Regenerate with `scripts/bench-estimator` (`scripts/bench-estimator --cost` for this part only), which "
        f"runs `{cmd}` (core/benches/estimator.rs) and then reports/estimator/cost.py.")
    add("")
    add(f"**Machine**: {cpu_model()}, nproc = {os.cpu_count()} (`nproc`: "
        f"{subprocess.run(['nproc'], capture_output=True, text=True).stdout.strip()}), {platform.system()} "
        f"{platform.release()}; {rustc}; `bench` profile = release (opt-level 3, lto = \"fat\", codegen-units = 1), "
        "no target-cpu flags. The machine is shared with other work: see the load below.")
    add("")
    add("**What is timed**: the paper kernels (`EstimatorSpec::paper(n, L·Ts)`: κ = μ = n, N = 0, mid-point "
        "rule, moment-corrected taps), Ts = 1 ms, L taps, estimating orders 0..=n from one window, with "
        "`Evaluation::Direct` (one dot product of L taps per order) or `Evaluation::SlidingMoments` (power "
        "moments updated per sample, cost independent of L) forced. One criterion iteration pushes a block of "
        "128 noisy samples into a warmed-up estimator; the figure is the median time per iteration / 128, "
        "i.e. per `push` call, with criterion's 95 % confidence interval of that median and, in parentheses, the "
        "fastest of the 30 samples (the least disturbed; 2 s of measurement per case). Load average "
        f"(1, 5, 15 min) before the benchmark: {load_before}, when this report was written: {loadavg()}; the "
        "benchmark itself keeps one core busy, more means other work shared the machine and the medians are "
        "inflated.")
    add("")
    add("## ns per sample")
    add("")
    head = "| taps | " + " | ".join(f"orders 0..={o} {e}" for o in ORDERS for e in ENGINES) + " | `Auto` picks (0..=1 / 0..=2) |"
    add(head)
    add("|---" * (2 + len(ORDERS) * len(ENGINES)) + "|")
    for n in TAPS:
        cells = []
        for o in ORDERS:
            for e in ENGINES:
                r = res[(o, e, n)]
                if r is None:
                    cells.append("refused (window too short)" if e == "moments" else "–")
                else:
                    cells.append(f"**{r['mean']:.1f}** [{r['lo']:.1f}, {r['hi']:.1f}] ({r['min']:.1f})")
        add(f"| {n} | " + " | ".join(cells) + f" | {auto_choice(1, n)} / {auto_choice(2, n)} |")
    add("")
    add("## Reading")
    add("")
    for o in ORDERS:
        m = [res[(o, "moments", n)] for n in TAPS if res[(o, "moments", n)] is not None]
        d = [(n, res[(o, "direct", n)]) for n in TAPS if res[(o, "direct", n)] is not None]
        if m:
            lo, hi = min(x["mean"] for x in m), max(x["mean"] for x in m)
            flo, fhi = min(x["min"] for x in m), max(x["min"] for x in m)
            add(f"* orders 0..={o}, sliding moments: medians {lo:.1f} – {hi:.1f} ns per sample over "
                f"{TAPS[-len(m)]}–{TAPS[-1]} taps (fastest samples {flo:.1f} – {fhi:.1f} ns): flat in the window, "
                f"while the window grows 100×.")
        if d:
            rates = [(o + 1) * n / r["min"] for n, r in d if n >= 100]
            add(f"* orders 0..={o}, direct: grows linearly with the window; "
                f"{min(rates):.2f} – {max(rates):.2f} multiply-adds per ns for ≥ 100 taps (fastest samples) "
                f"({o + 1} dot products of L taps per sample).")
        both = [(n, res[(o, "direct", n)], res[(o, "moments", n)]) for n in TAPS
                if res[(o, "direct", n)] is not None and res[(o, "moments", n)] is not None]
        if both:
            add(f"* orders 0..={o}, direct / moments (medians; fastest samples): "
                + ", ".join(f"{r['mean'] / s['mean']:.1f}× ({r['min'] / s['min']:.1f}×) at {n} taps"
                            for n, r, s in both) + ".")
    add("")
    mins = {o: min_moment_taps(o) for o in ORDERS}
    add("Shortest window the sliding-moment engine accepts for these kernels: "
        + ", ".join(f"{mins[o]} taps (orders 0..={o})" for o in ORDERS)
        + "; below it `Evaluation::SlidingMoments` is refused, with the message \"" + refusal(1, 10).replace("`", "'") + "\" (these taps "
        "are polynomial: what is short is the window), and `Auto` uses the direct FIR, the cheaper one at such "
        "lengths anyway.")
    add("")
    add(f"_Generated {time.strftime('%Y-%m-%d %H:%M %Z')}._")
    (HERE / "cost.md").write_text("\n".join(L) + "\n")
    print((HERE / "cost.md").read_text())


if __name__ == "__main__":
    main()
