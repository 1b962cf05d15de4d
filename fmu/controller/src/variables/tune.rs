//! The identification experiment's variables (`tune_*`): its settings, and what it measured
//! and proposes.

use fmi2_slave::model_description::{Causality, Declared, ScalarType, Start, Variability};
use modelfree_core::controller::config::{channel_label, input_label};
use modelfree_core::controller::ControllerConfig;

use super::{real, unnamed, Binding};

/// The identification experiment's parameters and outputs (`tune_*`).
pub(super) fn tune_variables(cfg: &ControllerConfig, b: &mut Declared<Binding>) {
    let m = cfg.m();
    let (out, par) = (Causality::Output, Causality::Parameter);
    let (disc, tun) = (Variability::Discrete, Variability::Tunable);
    let ch = |j: usize| channel_label(cfg, j);
    let ip = |i: usize| input_label(cfg, i);
    let settings = modelfree_core::tune::Settings::from_config(cfg);
    for i in 0..m {
        b.add_named(
            Binding::TuneAmplitude(i),
            real(
                par,
                tun,
                Some(settings.amplitude[i]),
                format!(
                    "Size of the tune experiment's excitation of {} (units of u)",
                    ip(i)
                ),
            )
            .with_min(0.0),
        );
    }
    for j in 0..m {
        b.add_named(
            Binding::TuneTimeConstant(j),
            real(
                par,
                tun,
                Some(settings.time_constant[j]),
                format!(
                    "Closed-loop time constant the tune proposal places the gains of {} at",
                    ch(j)
                ),
            )
            .with_unit("s")
            .with_min(0.0),
        );
        b.add_named(
            Binding::TuneDeviationLimit(j),
            real(
                par,
                tun,
                Some(settings.deviation_limit[j]),
                format!(
                    "Largest move of {} from its start the tune experiment may cause before it stops, u back at its held value (units of y; 0: no limit)",
                    ch(j)
                ),
            )
            .with_min(0.0),
        );
    }
    b.add_named(
        Binding::TuneRestTime,
        real(
            par,
            tun,
            Some(settings.rest_time),
            "Longest time the tune experiment holds u waiting for every y to be still before its excitation, else it refuses (tune_status -14); 0: as long as the experiment".to_string(),
        )
        .with_unit("s")
        .with_min(0.0),
    );
    b.add_named(
        Binding::TuneApply,
        unnamed(ScalarType::Boolean, par, tun)
            .with_start(Start::Boolean(false))
            .with_description(
                "Apply a successful tune experiment's proposal at once (else mode = 0 applies it)",
            ),
    );
    b.add_named(
        Binding::TuneStatus,
        unnamed(ScalarType::Integer, out, disc).with_description(
            "Tune experiment: 0 not run, 1 running, 2 done (proposal ready), 3 applied; negative: refused, nothing changed (-1 saturated, -2 no measurable response, -3 noise too large, -4 wrong direction / non-minimum phase, -5 relative degree > 2, -6 singular alpha, -7 bad sample, -8 aborted, -9 no rest, -10 settings, -11 deviation limit, -12 dead time too long, -13 not shown stable, -14 not at rest; the log says why and what to set)",
        ),
    );
    b.add_named(
        Binding::TuneDuration,
        real(
            out,
            disc,
            None,
            "Length of the tune experiment (the running one, else the one mode = 3 would start now)".into(),
        )
        .with_unit("s"),
    );
    for j in 0..m {
        b.add_named(
            Binding::TuneDeviation(j),
            real(
                out,
                disc,
                None,
                format!("Predicted worst deviation of {} during the tune experiment (from expected_plant_gain, else alpha)", ch(j)),
            ),
        );
        b.add_named(
            Binding::TuneDeviationMeasured(j),
            real(
                out,
                disc,
                None,
                format!(
                    "Worst deviation of the denoised {} measured during the last tune experiment",
                    ch(j)
                ),
            ),
        );
        b.add_named(
            Binding::TuneOrder(j),
            unnamed(ScalarType::Integer, out, disc).with_description(format!(
                "Order n (relative degree) the tune experiment found for {}",
                ch(j)
            )),
        );
        for i in 0..m {
            b.add_named(
                Binding::TuneAlphaMeasured(j, i),
                real(
                    out,
                    disc,
                    None,
                    format!(
                        "Measured high-frequency gain of {} on the n-th derivative of {}",
                        ip(i),
                        ch(j)
                    ),
                ),
            );
        }
        for i in 0..m {
            b.add_named(
                Binding::TuneAlpha(j, i),
                real(
                    out,
                    disc,
                    None,
                    format!(
                        "Proposed alpha[{},{}] (at the F-loop margin tune_margin against r_max)",
                        j + 1,
                        i + 1
                    ),
                ),
            );
        }
        b.add_named(
            Binding::TuneWindow(j),
            real(
                out,
                disc,
                None,
                format!("Estimation window the noise of {} advises (s; the proposed alpha is for window[{}])", ch(j), j + 1),
            )
            .with_unit("s"),
        );
        b.add_named(
            Binding::TuneNoise(j),
            real(
                out,
                disc,
                None,
                format!(
                    "Noise std of {} measured at rest by the tune experiment",
                    ch(j)
                ),
            ),
        );
        for (bind, what) in [
            (
                Binding::TuneDeadTime(j),
                "Dead time the tune experiment measured on",
            ),
            (
                Binding::TuneTau(j),
                "Closed-loop time constant the proposed gains are placed at (tune_time_constant, or slower for the dead time) for",
            ),
        ] {
            b.add_named(
                bind,
                real(out, disc, None, format!("{what} {}", ch(j)))
                    .with_unit("s"),
            );
        }
        for (bind, what) in [
            (Binding::TuneKp(j), "K_P"),
            (Binding::TuneKi(j), "K_I"),
            (Binding::TuneKd(j), "K_D"),
        ] {
            b.add_named(
                bind,
                real(
                    out,
                    disc,
                    None,
                    format!("Proposed {what} of {} (pole placement at tune_tau)", ch(j)),
                ),
            );
        }
    }
}
