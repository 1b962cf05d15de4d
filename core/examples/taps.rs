//! Print FIR taps for a list of estimator settings, for cross-checks against other
//! implementations (tests/estimator/test_algdiff.py) and for inspection.
//!
//! stdin, one case per line: `kappa mu N theta ts T rule der correction`
//! (T: seconds, or `wc=<rad/s>` for a window derived from a cutoff; theta: `min`, `free` or a number; rule: mid_point | trapezoidal | simpson | analytic;
//! correction: none | dc_gain | moments). stdout, one line per case:
//! `delay cutoff window degree noise_gain tap0 tap1 ...`, or `error <message>`.

use modelfree_core::estimator::*;
use std::io::BufRead;

fn case(line: &str) -> Result<String, String> {
    let f: Vec<&str> = line.split_whitespace().collect();
    if f.len() != 9 {
        return Err(format!("expected 9 fields, got {}", f.len()));
    }
    let num = |s: &str| s.parse::<f64>().map_err(|e| format!("{s}: {e}"));
    let theta = match f[3] {
        "min" => Theta::MinimalDelay,
        "free" => Theta::DelayFree,
        s => Theta::Given(num(s)?),
    };
    let rule = match f[6] {
        "mid_point" => Rule::MidPoint,
        "trapezoidal" => Rule::Trapezoidal,
        "simpson" => Rule::Simpson,
        "analytic" => Rule::Analytic,
        s => return Err(format!("unknown rule {s}")),
    };
    let correction = match f[8] {
        "none" => Correction::None,
        "dc_gain" => Correction::DcGain,
        "moments" => Correction::Moments,
        s => return Err(format!("unknown correction {s}")),
    };
    let der: usize = f[7].parse().map_err(|e| format!("der: {e}"))?;
    let ts = num(f[4])?;
    let spec = KernelSpec {
        kappa: num(f[0])?,
        mu: num(f[1])?,
        n_trunc: f[2].parse().map_err(|e| format!("N: {e}"))?,
        theta,
        window: match f[5].strip_prefix("wc=") {
            Some(wc) => Window::Cutoff(num(wc)?),
            None => Window::Length(num(f[5])?),
        },
    };
    let kernel = Kernel::new(spec, der, ts).map_err(|e| e.to_string())?;
    let taps = Taps::new(&kernel, der, ts, rule, correction).map_err(|e| e.to_string())?;
    let mut out = format!(
        "{:e} {:e} {:e} {} {:e}",
        taps.delay(),
        taps.cutoff(),
        kernel.window(),
        taps.degree_of_exactness(),
        taps.noise_gain()
    );
    for w in taps.taps() {
        out.push_str(&format!(" {w:e}"));
    }
    Ok(out)
}

fn main() {
    for line in std::io::stdin().lock().lines() {
        let line = line.expect("stdin is readable");
        match case(&line) {
            Ok(s) => println!("{s}"),
            Err(e) => println!("error {e}"),
        }
    }
}
