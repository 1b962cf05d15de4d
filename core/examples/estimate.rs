//! Stream samples through one or more streaming estimators, for the accuracy benchmark
//! (scripts/bench-estimator, reports/estimator/accuracy.md) and for inspection: the numbers are
//! those of the real `Estimator::push`.
//!
//! usage: `estimate [--ts TS] [--info] [--binary] SPEC...`
//!
//! SPEC = `kappa,mu,N,theta,T,max_order[,out[,engine[,rule[,correction]]]]`
//! - theta: `min`, `free` or a number in [-1, 1]; T: window in seconds;
//! - out: the derivative order written for this SPEC, or `all` (0..=max_order; default `all`);
//! - engine: `auto` (default), `direct` or `moments`;
//! - rule: `mid_point` (default), `trapezoidal`, `simpson`, `analytic`;
//! - correction: `moments` (default), `dc_gain`, `none`.
//!
//! stdin: the samples (whitespace separated, taken every TS seconds, default 1e-3).
//! stdout: one row per sample with the selected estimates of every SPEC in turn, as text
//! (`{:e}`, space separated) or, with `--binary`, as little-endian f64 (row-major).
//! `--info` reads no samples and prints one line per SPEC instead:
//! `taps delay sliding_moments noise_gain(0) .. noise_gain(max_order)`.

use modelfree_core::estimator::streaming::Evaluation;
use modelfree_core::estimator::*;
use std::io::{Read, Write};

struct Case {
    estimator: Estimator,
    /// None: every order.
    out: Option<usize>,
}

fn parse_spec(s: &str, ts: f64) -> Result<Case, String> {
    let f: Vec<&str> = s.split(',').collect();
    if !(6..=10).contains(&f.len()) {
        return Err(format!("{s}: expected 6 to 10 comma-separated fields"));
    }
    let num = |x: &str| x.parse::<f64>().map_err(|e| format!("{x}: {e}"));
    let int = |x: &str| x.parse::<usize>().map_err(|e| format!("{x}: {e}"));
    let theta = match f[3] {
        "min" => Theta::MinimalDelay,
        "free" => Theta::DelayFree,
        x => Theta::Given(num(x)?),
    };
    let max_order = int(f[5])?;
    let out = match f.get(6).copied().unwrap_or("all") {
        "all" => None,
        x => {
            let o = int(x)?;
            if o > max_order {
                return Err(format!("{s}: out order {o} > max_order {max_order}"));
            }
            Some(o)
        }
    };
    let evaluation = match f.get(7).copied().unwrap_or("auto") {
        "auto" => Evaluation::Auto,
        "direct" => Evaluation::Direct,
        "moments" => Evaluation::SlidingMoments,
        x => return Err(format!("unknown engine {x}")),
    };
    let rule = match f.get(8).copied().unwrap_or("mid_point") {
        "mid_point" => Rule::MidPoint,
        "trapezoidal" => Rule::Trapezoidal,
        "simpson" => Rule::Simpson,
        "analytic" => Rule::Analytic,
        x => return Err(format!("unknown rule {x}")),
    };
    let correction = match f.get(9).copied().unwrap_or("moments") {
        "none" => Correction::None,
        "dc_gain" => Correction::DcGain,
        "moments" => Correction::Moments,
        x => return Err(format!("unknown correction {x}")),
    };
    let spec = EstimatorSpec {
        kernel: KernelSpec {
            kappa: num(f[0])?,
            mu: num(f[1])?,
            n_trunc: int(f[2])?,
            theta,
            window: Window::Length(num(f[4])?),
        },
        max_order,
        rule,
        correction,
        evaluation,
    };
    let estimator = Estimator::new(&spec, ts).map_err(|e| format!("{s}: {e}"))?;
    Ok(Case { estimator, out })
}

fn run() -> Result<(), String> {
    let mut ts = 1e-3;
    let (mut info, mut binary) = (false, false);
    let mut specs = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--info" => info = true,
            "--binary" => binary = true,
            "--ts" => {
                let v = args.next().ok_or("--ts needs a value")?;
                ts = v.parse().map_err(|e| format!("--ts {v}: {e}"))?;
            }
            _ => specs.push(a),
        }
    }
    if specs.is_empty() {
        return Err("no SPEC given (see the header of core/examples/estimate.rs)".into());
    }
    let mut cases = specs
        .iter()
        .map(|s| parse_spec(s, ts))
        .collect::<Result<Vec<_>, _>>()?;
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    let io = |e: std::io::Error| e.to_string();
    if info {
        for c in &cases {
            let e = &c.estimator;
            write!(
                w,
                "{} {:e} {}",
                e.len(),
                e.delay(),
                e.uses_sliding_moments()
            )
            .map_err(io)?;
            for n in 0..=e.max_order() {
                write!(w, " {:e}", e.taps(n).noise_gain()).map_err(io)?;
            }
            writeln!(w).map_err(io)?;
        }
        return w.flush().map_err(io);
    }
    let mut input = String::new();
    std::io::stdin().read_to_string(&mut input).map_err(io)?;
    let mut row = Vec::new();
    for tok in input.split_whitespace() {
        let y: f64 = tok.parse().map_err(|e| format!("sample {tok}: {e}"))?;
        row.clear();
        for c in cases.iter_mut() {
            let est = c
                .estimator
                .push(y)
                .map_err(|_| format!("non-finite sample {tok}"))?;
            match c.out {
                Some(o) => row.push(est[o]),
                None => row.extend_from_slice(est),
            }
        }
        if binary {
            for v in &row {
                w.write_all(&v.to_le_bytes()).map_err(io)?;
            }
        } else {
            let line: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
            writeln!(w, "{}", line.join(" ")).map_err(io)?;
        }
    }
    w.flush().map_err(io)
}

fn main() {
    if let Err(e) = run() {
        eprintln!("estimate: {e}");
        std::process::exit(2);
    }
}
