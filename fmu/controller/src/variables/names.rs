//! Each variable's name, made from its binding and nowhere else: the table declares every
//! variable by its binding, and the command-line tool, the master's users, the plots, the
//! benchmarks and the reliability harness ask a binding for the name they need.

use fmi2_slave::model_description::{element_name, Named};

use modelfree_core::tune::Setting;

use super::Binding;

impl Binding {
    /// The array (or scalar) name and the 0-based indices of the element.
    pub fn parts(self) -> (&'static str, Vec<usize>) {
        use Binding::*;
        let (base, ix): (&str, &[usize]) = match self {
            Y(j) => ("y", &[j]),
            YRef(j) => ("y_ref", &[j]),
            DyRef(j) => ("dy_ref", &[j]),
            DdyRef(j) => ("ddy_ref", &[j]),
            Setpoint(j) => ("setpoint", &[j]),
            UApplied(i) => ("u_applied", &[i]),
            UManual(i) => ("u_manual", &[i]),
            U(i) => ("u", &[i]),
            F(j) => ("F", &[j]),
            Yf(j) => ("y_f", &[j]),
            Dy(j) => ("dy", &[j]),
            Ddy(j) => ("ddy", &[j]),
            RefUsed(j) => ("y_ref_used", &[j]),
            BadSamples => ("bad_samples", &[]),
            URunaway(i) => ("u_runaway", &[i]),
            Alpha(j, i) => ("alpha", &[j, i]),
            Beta(j) => ("beta", &[j]),
            Kp(j) => ("Kp", &[j]),
            Ki(j) => ("Ki", &[j]),
            Kd(j) => ("Kd", &[j]),
            TransitionTime(j) => ("transition_time", &[j]),
            Window(j) => ("window", &[j]),
            UMin(i) => ("u_min", &[i]),
            UMax(i) => ("u_max", &[i]),
            RateMax(i) => ("rate_max", &[i]),
            SamplePeriod => ("sample_period", &[]),
            Mode => ("mode", &[]),
            RMax(j) => ("r_max", &[j]),
            TuneAmplitude(i) => ("tune_amplitude", &[i]),
            TuneTimeConstant(j) => ("tune_time_constant", &[j]),
            TuneDeviationLimit(j) => ("tune_deviation_limit", &[j]),
            TuneRestTime => ("tune_rest_time", &[]),
            TuneApply => ("tune_apply", &[]),
            TuneStatus => ("tune_status", &[]),
            TuneDuration => ("tune_duration", &[]),
            TuneDeviation(j) => ("tune_deviation", &[j]),
            TuneDeviationMeasured(j) => ("tune_deviation_measured", &[j]),
            TuneOrder(j) => ("tune_order", &[j]),
            TuneAlphaMeasured(j, i) => ("tune_alpha_measured", &[j, i]),
            TuneAlpha(j, i) => ("tune_alpha", &[j, i]),
            TuneWindow(j) => ("tune_window", &[j]),
            TuneNoise(j) => ("tune_noise", &[j]),
            TuneKp(j) => ("tune_Kp", &[j]),
            TuneKi(j) => ("tune_Ki", &[j]),
            TuneKd(j) => ("tune_Kd", &[j]),
            TuneDeadTime(j) => ("tune_dead_time", &[j]),
            TuneTau(j) => ("tune_tau", &[j]),
        };
        (base, ix.to_vec())
    }

    /// The array's name (`u` for `u[2]`), or the scalar's.
    pub fn base(self) -> &'static str {
        self.parts().0
    }
}

impl Named for Binding {
    /// `u[2]` for `U(1)`: indices are 1-based in names.
    fn name(&self) -> String {
        let (base, ix) = self.parts();
        let one_based: Vec<usize> = ix.iter().map(|k| k + 1).collect();
        element_name(base, &one_based)
    }
}

impl From<Setting> for Binding {
    /// The variable that holds an experiment's setting.
    fn from(s: Setting) -> Binding {
        match s {
            Setting::Amplitude(i) => Binding::TuneAmplitude(i),
            Setting::TimeConstant(j) => Binding::TuneTimeConstant(j),
            Setting::DeviationLimit(j) => Binding::TuneDeviationLimit(j),
            Setting::RestTime => Binding::TuneRestTime,
            Setting::OperatingPoint(i) => Binding::UManual(i),
        }
    }
}

/// The FMU's name of an experiment's setting (`tune_amplitude[2]`): the core's messages name
/// settings through this ([`modelfree_core::tune::Namer`]).
pub fn setting_name(s: Setting) -> String {
    Binding::from(s).name()
}
