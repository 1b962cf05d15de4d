//! `modelfree tune`: the identification experiment analysed from a record, and the tuned
//! configuration written with its evidence.

use std::fmt::Write as _;
use std::path::Path;

use modelfree_core::controller::config::channel_label;
use modelfree_core::controller::ControllerConfig;
use modelfree_core::tune::{self, offline};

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

/// The evidence block written above the tuned configuration.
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
        cfg.design_period()
    );
    let _ = writeln!(s, "# Evidence (measured by the project's own estimators):");
    let margins = modelfree_core::controller::stability::report(tuned);
    for (j, margin) in margins.iter().enumerate() {
        let row: Vec<String> = (0..m)
            .map(|i| format!("{:.4e}", p.alpha_measured[j * m + i]))
            .collect();
        let _ = writeln!(
            s,
            "#   {}: relative degree {} (order {} configured), measured alpha [{}], noise std {:.3e}",
            channel_label(cfg, j),
            p.order[j],
            cfg.channel[j].order,
            row.join(", "),
            p.noise[j]
        );
        let _ = writeln!(
            s,
            "#     window {} s -> {} s; r_max there {:.4}, alpha_true/alpha {:.4}: margin x{:.2}; gains from tau = {} s",
            cfg.channel[j].estimator.window,
            tuned.channel[j].estimator.window,
            margin.r_max,
            margin.expected_ratio.unwrap_or(f64::NAN),
            margin.margin.unwrap_or(f64::NAN),
            tau_of(tuned, j)
        );
        let asked = p.time_constant_asked[j];
        let _ = writeln!(
            s,
            "#     dead time {:.3e} s (sd {:.1e} s), lag after it {:.3e} s{}",
            p.dead_time[j],
            p.dead_time_sd[j],
            p.lag[j],
            if tau_of(tuned, j) > asked * (1.0 + 1e-9) {
                format!(
                    ": tau slowed down from {asked} s to {:.4e} s (x{:.2}) for it",
                    tau_of(tuned, j),
                    tau_of(tuned, j) / asked
                )
            } else {
                String::new()
            }
        );
    }
    let _ = writeln!(
        s,
        "# The experiment's worst deviation of the denoised y: {:?}",
        state.deviation
    );
    s
}

fn tau_of(cfg: &ControllerConfig, j: usize) -> f64 {
    tune::default_time_constant(&cfg.channel[j])
}

/// `modelfree tune CONFIG --from-csv DATA -o TUNED`.
pub fn from_csv(config: &Path, data: &Path, out: &Path, keep_window: bool) -> Result<(), String> {
    let (cfg, _) = crate::load(config)?;
    let (u, y) = read_record(data, cfg.m(), cfg.design_period())?;
    let settings = tune::Settings::from_config(&cfg);
    let outcome = offline::analyze(&cfg, &settings, &u, &y)
        .map_err(|e| format!("{}: {e}", config.display()))?;
    let tuned = proposal(&cfg, &outcome, &data.display().to_string(), keep_window)?;
    let text = format!(
        "{}{}",
        evidence(
            &cfg,
            &data.display().to_string(),
            y.len(),
            &outcome.state,
            &tuned
        ),
        tuned.to_toml()
    );
    write_config(&text, out)
}

/// The outcome's readable block on standard output, then the tuned configuration, or the
/// refusal (naming `source`) when the experiment did not conclude.
pub fn proposal(
    cfg: &ControllerConfig,
    outcome: &offline::Outcome,
    source: &str,
    keep_window: bool,
) -> Result<ControllerConfig, String> {
    let mut block = String::new();
    let _ = tune::describe(&outcome.state, cfg.design_period(), &mut block);
    if let Err(f) = &outcome.result {
        return Err(format!("{source}: tune refused, nothing written: {f}"));
    }
    println!("{block}");
    let (tuned, note) = offline::checked_config(cfg, &outcome.state.proposal, !keep_window)
        .map_err(|e| format!("tuned configuration: {e}"))?;
    if let Some(note) = note {
        eprintln!("warning: {note}");
    }
    Ok(tuned)
}

/// Writes a tuned configuration's text after checking that it reads back.
pub fn write_config(text: &str, out: &Path) -> Result<(), String> {
    ControllerConfig::from_toml(text)
        .map_err(|e| format!("tuned configuration does not read back: {e}"))?;
    std::fs::write(out, text).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}
