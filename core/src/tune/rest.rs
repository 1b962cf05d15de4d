//! The rest before the excitation: u held until every y is still, or the experiment refused.

use super::{Design, Failure, Settings, State};

/// How many standard deviations of its noise a drift may reach and still count as still.
pub const REST_SIGMAS: f64 = 3.0;

impl Design {
    /// The rest before the excitation, at sample `s.k` of the plan with `est` after it:
    /// whether to hold u for this sample (not counted in the plan), or a refusal. Over the last
    /// half of the planned rest, and then over every such span, the drift of each denoised y
    /// is measured; y is still when it drifts less than the excitation moves it (its declared
    /// deviation over the excitation's duration) or than three standard deviations of the
    /// drift's noise. u is held until every y is still, at most `tune_rest_time`. No
    /// allocation.
    pub fn rest(
        &self,
        settings: &Settings,
        s: &mut State,
        est: &[[f64; 3]],
    ) -> Result<bool, Failure> {
        let rest = s.plan.rest;
        if s.k + 1 > rest || rest < 2 {
            return Ok(false);
        }
        let span = rest / 2;
        let now = s.k + s.waited;
        let mark = |s: &mut State| {
            for (m, e) in s.rest_mark.iter_mut().zip(est) {
                *m = e[0];
            }
            s.rest_from = now;
        };
        if s.k + 1 < rest {
            if s.k + 1 + span == rest {
                mark(s);
            }
            return Ok(false);
        }
        if now - s.rest_from < span {
            return Ok(true);
        }
        let ts = self.ts;
        let dt = (now - s.rest_from) as f64 * ts;
        let excitation = (s.plan.samples() - rest) as f64 * ts;
        let mut worst: Option<(usize, f64, f64)> = None;
        for j in 0..self.m {
            let drift = (est[j][0] - s.rest_mark[j]) / dt;
            let noise = s.analysis.dy_noise(j) / self.gain1[j];
            let sd = core::f64::consts::SQRT_2 * noise * self.gain0[j] / dt;
            let still = (s.plan.deviation[j] / excitation).max(REST_SIGMAS * sd);
            let worse = worst.is_none_or(|(_, d, st)| drift.abs() / still > d.abs() / st);
            if drift.abs() > still && worse {
                worst = Some((j, drift, still));
            }
        }
        let drift_of = |s: &State, j: usize| (est[j][0] - s.rest_mark[j]) / dt;
        let Some((j, drift, still)) = worst else {
            return Ok(false);
        };
        let waited = (now + 1) as f64 * ts;
        let limit = if settings.rest_time > 0.0 {
            settings.rest_time
        } else {
            s.plan.samples() as f64 * ts
        };
        if waited + span as f64 * ts > limit {
            // How long the drift's decay since the previous check asks for (0: it did not
            // decay, or there was no previous check).
            let prev = s.drift[j];
            let needed = if s.waited > 0 && prev * drift > 0.0 && prev.abs() > drift.abs() {
                let rate = libm::log(prev / drift) / dt;
                waited + libm::log(drift.abs() / still) / rate
            } else {
                0.0
            };
            return Err(Failure::NotAtRest {
                channel: j,
                drift,
                still,
                waited,
                needed,
            });
        }
        for j in 0..self.m {
            s.drift[j] = drift_of(s, j);
        }
        mark(s);
        Ok(true)
    }
}
