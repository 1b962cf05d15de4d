//! `modelfree tune`: the identification experiment analysed from a record, and the tuned
//! configuration written with its evidence.

use std::fmt::Write as _;
use std::path::Path;

use modelfree_core::controller::config::channel_label;
use modelfree_core::controller::{ControllerConfig, Validated};
use modelfree_core::numbers::{exact, sig, Nums, ESTIMATE_DIGITS};
use modelfree_core::tune::{self, offline};
use modelfree_fmu::variables::setting_name;

mod check;
pub mod plant;

/// Rows of m values, one per sample.
type Rows = Vec<Vec<f64>>;

/// Rows (u, y) of a record with columns t, u1..um, y1..ym sampled every `ts`.
pub fn read_record(path: &Path, m: usize, ts: f64) -> Result<(Rows, Rows), String> {
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(false)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let (mut u, mut y) = (Vec::new(), Vec::new());
    let mut t_prev: Option<f64> = None;
    for (n, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        let line = n + 1;
        let nums: Result<Vec<f64>, _> = rec.iter().map(str::parse::<f64>).collect();
        let Ok(nums) = nums else {
            if n == 0 {
                continue; // a header line
            }
            return Err(format!(
                "{}: line {line}: not a row of numbers",
                path.display()
            ));
        };
        if nums.len() != 1 + 2 * m {
            return Err(format!(
                "{}: line {line}: {} columns, expected {} (t, u1..u{m}, y1..y{m})",
                path.display(),
                nums.len(),
                1 + 2 * m
            ));
        }
        let t = nums[0];
        if let Some(tp) = t_prev {
            if ((t - tp) - ts).abs() > 1e-6 * ts {
                return Err(format!(
                    "{}: line {line}: t = {t} follows {tp}: the record must be sampled every sample_period = {ts} s",
                    path.display()
                ));
            }
        }
        t_prev = Some(t);
        u.push(nums[1..=m].to_vec());
        y.push(nums[1 + m..].to_vec());
    }
    if y.is_empty() {
        return Err(format!("{}: no data rows", path.display()));
    }
    Ok((u, y))
}

/// The evidence block written above the tuned configuration, each line a comment; the
/// terminal shows the same lines (see [`show`]), so that what a user reads is what the file
/// holds. Settings are printed exactly as the configuration below holds them, estimates at
/// four significant digits; a setting the tuner adjusted shows "measured -> applied".
pub fn evidence(
    cfg: &ControllerConfig,
    source: &str,
    samples: usize,
    state: &tune::State,
    tuned: &ControllerConfig,
) -> String {
    let p = &state.proposal;
    let m = cfg.m();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Tuned by `modelfree tune` from {source} ({samples} samples, Ts = {} s).",
        exact(cfg.design_period())
    );
    let _ = writeln!(s, "# Evidence (measured by the project's own estimators):");
    let margins = modelfree_core::controller::stability::report(tuned);
    for (j, margin) in margins.iter().enumerate() {
        let row = |a: &[f64]| a[j * m..(j + 1) * m].to_vec();
        let _ = writeln!(
            s,
            "#   {}: relative degree {} (order {} configured), measured alpha {}, noise std {}, dead time {} s (sd {} s), lag after it {} s",
            channel_label(cfg, j),
            p.order[j],
            cfg.channel[j].order,
            Nums(&row(&p.alpha_measured), ESTIMATE_DIGITS),
            sig(p.noise[j]),
            sig(p.dead_time[j]),
            sig(p.dead_time_sd[j]),
            sig(p.lag[j]),
        );
        let (w0, w1) = (
            cfg.channel[j].estimator.window,
            tuned.channel[j].estimator.window,
        );
        let window = if w0 == w1 {
            format!("window {} s", exact(w1))
        } else {
            format!(
                "window {} s -> {} s (the noise's advice)",
                exact(w0),
                exact(w1)
            )
        };
        let applied: Vec<f64> = tuned.alpha[j].clone();
        let proposed = row(&p.alpha);
        // (Recomputed for the applied window: equal but for the last bits when it is the same.)
        let same = proposed
            .iter()
            .zip(&applied)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * b.abs());
        let alpha = if same {
            format!("alpha {}", Nums(&applied, 0))
        } else {
            format!(
                "alpha {} -> {} (rescaled to the window's margin)",
                Nums(&proposed, ESTIMATE_DIGITS),
                Nums(&applied, 0)
            )
        };
        let _ = writeln!(
            s,
            "#     applied: {window}; {alpha}: r_max {}, alpha_true/alpha {}, margin x{}",
            sig(margin.r_max),
            sig(margin.expected_ratio.unwrap_or(f64::NAN)),
            sig(margin.margin.unwrap_or(f64::NAN)),
        );
        let (asked, tau) = (p.time_constant_asked[j], tau_of(tuned, j));
        let tau = if tau > asked * (1.0 + 1e-9) {
            format!(
                "tau {} s -> {} s (x{}, slowed down until the loop is shown stable and well damped on the identified model)",
                exact(asked),
                sig(tau),
                sig(tau / asked)
            )
        } else {
            format!("tau {} s", exact(tau))
        };
        let c = &tuned.channel[j];
        let _ = writeln!(
            s,
            "#     applied: {tau}; Kp {}, Ki {}, Kd {}",
            exact(c.kp),
            exact(c.ki),
            exact(c.kd)
        );
    }
    let _ = writeln!(
        s,
        "# The experiment's worst deviation of the denoised y: {}",
        Nums(&state.deviation, ESTIMATE_DIGITS)
    );
    s
}

/// The evidence lines as the terminal shows them: without the comment marks.
pub fn show(evidence: &str) {
    print!("{}", uncomment(evidence));
}

fn uncomment(evidence: &str) -> String {
    evidence
        .lines()
        .map(|l| format!("{}\n", l.strip_prefix("# ").unwrap_or(l)))
        .collect()
}

fn tau_of(cfg: &ControllerConfig, j: usize) -> f64 {
    tune::default_time_constant(&cfg.channel[j])
}

/// A refusal as the command line says it: the reason, and the start value that would let the
/// experiment run where one can be computed.
pub fn refusal(f: &tune::Failure) -> String {
    // The settings named as `--start-value` takes them: the controller FMU's variables.
    let message = f.named(&setting_name);
    match f.remedy() {
        Some(r) => format!(
            "{message}; add --start-value controller.{} {} ({})",
            setting_name(r.setting),
            exact(r.value),
            r.why
        ),
        None => message,
    }
}

/// `modelfree tune CONFIG --from-csv DATA -o TUNED`.
pub fn from_csv(config: &Path, data: &Path, out: &Path, keep_window: bool) -> Result<(), String> {
    let (cfg, _) = crate::load(config)?;
    let (u, y) = read_record(data, cfg.m(), cfg.design_period())?;
    let settings = tune::Settings::from_config(&cfg);
    let outcome = offline::analyze(&cfg, &settings, &u, &y)
        .map_err(|e| format!("{}: {e}", config.display()))?;
    let tuned = proposal(&cfg, &outcome, &data.display().to_string(), keep_window)?;
    let lines = evidence(
        &cfg,
        &data.display().to_string(),
        y.len(),
        &outcome.state,
        &tuned,
    );
    show(&lines);
    write_config(&format!("{lines}{}", tuned.to_toml()), &tuned, out)
}

/// The tuned configuration, or the refusal (naming `source`) when the experiment did not
/// conclude.
pub fn proposal(
    cfg: &ControllerConfig,
    outcome: &offline::Outcome,
    source: &str,
    keep_window: bool,
) -> Result<Validated, String> {
    if let Err(f) = &outcome.result {
        return Err(format!(
            "{source}: tune refused, nothing written: {}",
            refusal(f)
        ));
    }
    let (tuned, note) = offline::checked_config(cfg, &outcome.state.proposal, !keep_window)
        .map_err(|e| format!("tuned configuration: {e}"))?;
    if let Some(note) = note {
        eprintln!("warning: {note}");
    }
    Ok(tuned)
}

/// Writes a tuned configuration's text after checking that it reads back as `tuned` (validated
/// when it was made, so equal means valid).
pub fn write_config(text: &str, tuned: &Validated, out: &Path) -> Result<(), String> {
    let back = ControllerConfig::parse_toml(text)
        .map_err(|e| format!("tuned configuration does not read back: {e}"))?;
    if back != **tuned {
        return Err(
            "tuned configuration does not read back as written (please report this)".into(),
        );
    }
    std::fs::write(out, text).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}
