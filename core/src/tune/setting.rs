//! The experiment's settings a message points the user at, each with its one rule.
//!
//! Core names a setting as the configuration does (`input[2].tune_amplitude`); a layer with
//! names of its own (the FMU's variable table: `tune_amplitude[2]`) passes a [`Namer`], so
//! that a refusal there names what its user can set.

use alloc::format;
use alloc::string::String;
use core::fmt;

/// A setting of the identification experiment, by its input or channel (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Setting {
    /// Size of the excitation of input i (units of u_i).
    Amplitude(usize),
    /// Requested closed-loop time constant τ of channel j (s).
    TimeConstant(usize),
    /// Largest move of the denoised y_j from its start (units of y_j; 0: no limit).
    DeviationLimit(usize),
    /// Rest before the first change of u (s; 0: as long as the experiment).
    RestTime,
    /// The operating point of input i: u held in manual (units of u_i).
    OperatingPoint(usize),
}

/// Names a setting for the user who reads the message.
pub type Namer<'a> = &'a dyn Fn(Setting) -> String;

impl Setting {
    /// Why `v` is not a value of this setting, or None if it is one.
    pub fn refuses(self, v: f64) -> Option<&'static str> {
        let (ok, why) = match self {
            Setting::Amplitude(_) => (v > 0.0, "must be a finite number > 0 (units of u)"),
            Setting::TimeConstant(_) => (v > 0.0, "must be a finite number > 0 s"),
            Setting::DeviationLimit(_) => (
                v >= 0.0,
                "must be a finite number >= 0 (units of y; 0: no limit)",
            ),
            Setting::RestTime => (
                v >= 0.0,
                "must be a finite number >= 0 s (0: as long as the experiment)",
            ),
            Setting::OperatingPoint(_) => (true, "must be finite"),
        };
        (!(ok && v.is_finite())).then_some(why)
    }

    /// `name = v: why`, if the rule refuses `v`; the setting named by `name`.
    pub fn check(self, v: f64, name: Namer) -> Result<(), String> {
        match self.refuses(v) {
            Some(why) => Err(self.refusal(v, why, name)),
            None => Ok(()),
        }
    }

    /// The message for a value `v` this setting refused, and why.
    pub fn refusal(self, v: f64, why: &str, name: Namer) -> String {
        format!("{} = {v}: {why}", name(self))
    }

    /// Core's name for it: the configuration's key (a [`Namer`] as `&Setting::key`).
    pub fn key(self) -> String {
        match self {
            Setting::Amplitude(i) => format!("input[{}].tune_amplitude", i + 1),
            Setting::TimeConstant(j) => format!("channel[{}].tune_time_constant", j + 1),
            Setting::DeviationLimit(j) => format!("channel[{}].tune_deviation_limit", j + 1),
            Setting::RestTime => String::from("tune_rest_time"),
            Setting::OperatingPoint(i) => format!("input[{}].u0", i + 1),
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.key())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_rule_refuses_what_it_says_and_names_the_setting() {
        assert_eq!(Setting::Amplitude(1).refuses(0.5), None);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(Setting::Amplitude(1).refuses(bad).is_some(), "{bad}");
            assert!(Setting::TimeConstant(0).refuses(bad).is_some(), "{bad}");
        }
        assert_eq!(Setting::DeviationLimit(0).refuses(0.0), None);
        assert_eq!(Setting::RestTime.refuses(0.0), None);
        assert!(Setting::RestTime.refuses(-0.1).is_some());
        assert!(Setting::OperatingPoint(0).refuses(f64::NAN).is_some());
        assert_eq!(Setting::OperatingPoint(0).refuses(-3.0), None);
        assert_eq!(
            Setting::Amplitude(1)
                .check(-2.0, &Setting::key)
                .unwrap_err(),
            "input[2].tune_amplitude = -2: must be a finite number > 0 (units of u)"
        );
        let fmu = |s: Setting| format!("<{s:?}>");
        assert_eq!(
            Setting::RestTime.check(-1.0, &fmu).unwrap_err(),
            "<RestTime> = -1: must be a finite number >= 0 s (0: as long as the experiment)"
        );
    }
}
