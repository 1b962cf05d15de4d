//! The measurements of an experiment, from the applied u and the channels' estimates only, and
//! the proposal made from them.

use super::Design;
use crate::controller::config::{ControllerConfig, FForm};
use crate::controller::stability;
use crate::estimator::{Estimator, EstimatorSpec, Rule};
use alloc::vec;
use alloc::vec::Vec;

/// Rest samples (per channel, after its estimator's windows are filled) the noise needs.
pub const NOISE_SAMPLES: usize = 20;
/// How far the advised window may grow beyond the configured one before the noise is called too
/// large.
pub const MAX_WINDOW_GROWTH: f64 = 8.0;
/// The onset of a response: y_f first further than DETECT times its noise at rest from its mean
/// before the jump (over a block of a few hundred correlated samples, noise alone stays within).
pub const DETECT: f64 = 5.0;

/// The F loop of one channel and order at its configured window: the pulse response of its
/// derivative taps and the smoother taps the margin is computed from, and its noise gain.
#[derive(Clone, Debug)]
struct LoopData {
    c: Vec<f64>,
    a: Vec<f64>,
    noise_gain: f64,
}

/// The F-loop data of every channel at its configured window, for orders 1 and 2 (None where
/// the window is too short for that order).
#[derive(Clone, Debug)]
pub struct Margins {
    form: FForm,
    data: Vec<[Option<LoopData>; 2]>,
}

impl Margins {
    /// For a validated configuration (allocates).
    pub fn at_configured_windows(cfg: &ControllerConfig) -> Self {
        let ts = cfg.design_period();
        let data = cfg
            .channel
            .iter()
            .map(|c| {
                let one = |n: usize| -> Option<LoopData> {
                    let spec = c.estimator.spec(n).ok()?;
                    let est = Estimator::new(&spec, ts).ok()?;
                    let smoother = Estimator::new(
                        &EstimatorSpec {
                            max_order: 0,
                            rule: Rule::Analytic,
                            ..spec
                        },
                        ts,
                    )
                    .ok()?;
                    Some(LoopData {
                        c: stability::pulse_response(est.taps(n).taps(), n, ts),
                        a: smoother.taps(0).taps().to_vec(),
                        noise_gain: est.taps(n).noise_gain(),
                    })
                };
                [one(1), one(2)]
            })
            .collect();
        Margins {
            form: cfg.f_form,
            data,
        }
    }

    /// r_max of channel j with an order-n model and a dead time of `dead` samples (a
    /// frequency sweep; allocates only for a dead time).
    pub fn r_max(&self, j: usize, n: usize, dead: usize) -> Option<f64> {
        let d = self.data.get(j)?.get(n.checked_sub(1)?)?.as_ref()?;
        Some(if dead == 0 {
            stability::max_gain_ratio(self.form, &d.c, &d.a)
        } else {
            stability::max_gain_ratio(self.form, &stability::delayed(&d.c, dead), &d.a)
        })
    }

    /// White-noise gain of channel j's order-n derivative taps.
    pub fn noise_gain(&self, j: usize, n: usize) -> Option<f64> {
        let d = self.data.get(j)?.get(n.checked_sub(1)?)?.as_ref()?;
        Some(d.noise_gain)
    }
}

crate::plain_data! {
    /// The running measurements (plain data; fixed shapes, so nothing allocates per sample).
    pub struct Analysis {
        pub(super) m: usize,
        /// Samples observed.
        pub(super) k: usize,
        /// History of each channel's dy, ring of `ring` samples: ring[j*len + slot].
        pub(super) hist: Vec<f64>,
        /// The same history of each channel's y_f.
        pub(super) hist_f: Vec<f64>,
        pub(super) ring: usize,
        pub(super) pos: usize,
        /// u of the last sample, y_f of the last sample, y_f of the first.
        pub(super) last_u: Vec<f64>,
        pub(super) prev_yf: Vec<f64>,
        pub(super) y0: Vec<f64>,
        /// Samples since u last changed.
        pub(super) run: usize,
        /// Changes of u seen.
        pub(super) changes: usize,
        /// Σ of squared second differences of dy at rest, and their count, per channel.
        pub(super) noise_sum: Vec<f64>,
        pub(super) noise_n: Vec<usize>,
        /// Σ of the squared measurements of virtual jumps at rest (one and three windows
        /// after), per channel: the noise of a measurement, correlations included.
        pub(super) vs1: Vec<f64>,
        pub(super) vs2: Vec<f64>,
        /// The jump being measured.
        pub(super) ev_active: bool,
        pub(super) ev_valid: bool,
        pub(super) ev_input: usize,
        pub(super) ev_kb: usize,
        pub(super) ev_kend: usize,
        pub(super) ev_du: f64,
        pub(super) ev_tw: f64,
        pub(super) ev_w: f64,
        pub(super) ev_base: Vec<f64>,
        pub(super) ev_slope: Vec<f64>,
        pub(super) ev_d1: Vec<f64>,
        pub(super) ev_d2: Vec<f64>,
        /// The displacement after the first jump of an input.
        pub(super) disp_active: bool,
        pub(super) disp_input: usize,
        pub(super) disp_kb: usize,
        pub(super) disp_y0: Vec<f64>,
        /// Smallest and largest displacement of y_j after input i's first jump ([j*m + i]).
        pub(super) disp_min: Vec<f64>,
        pub(super) disp_max: Vec<f64>,
        /// Sign of each input's first jump (0: none yet).
        pub(super) first_du: Vec<f64>,
        /// Σ ΔD1·Δu at one and two windows after each jump ([j*m + i]).
        pub(super) s1: Vec<f64>,
        pub(super) s2: Vec<f64>,
        /// Σ Δu² times the ratio of the two measurements' ages after the jump ([j*m + i]).
        pub(super) bsum: Vec<f64>,
        /// Σ Δu² and the number of jumps measured, per input.
        pub(super) uu: Vec<f64>,
        pub(super) events: Vec<usize>,
        /// The same sums measured after the dead time: each pair's measurement moved by the lag
        /// of its response's onset after the input's first jump ([j*m + i]).
        pub(super) s1d: Vec<f64>,
        pub(super) s2d: Vec<f64>,
        /// Σ Δu² of the jumps measured after the dead time ([j*m + i]).
        pub(super) uud: Vec<f64>,
        /// Σ Δu² times the samples from the jump's mean time to the end of its ramp, per input.
        pub(super) lead: Vec<f64>,
        /// After input i's first jump: when |y_f,j − its mean before| first passed the threshold
        /// (samples after the jump, fractional; infinite: never), the threshold, the lag from the
        /// end of the jump the measurements of pair [j*m + i] move by, and the jump's size.
        pub(super) cross: Vec<f64>,
        pub(super) thr: Vec<f64>,
        pub(super) shift: Vec<usize>,
        pub(super) first_amp: Vec<f64>,
        /// Samples from input i's first jump to the next change of u.
        pub(super) first_len: Vec<usize>,
        /// The jump being measured: is it its input's first, each channel's y_f mean before it,
        /// its detection threshold, where it crossed (absolute sample, fractional; infinite:
        /// not yet), the lag its measurement after the dead time is due at, whether that was taken,
        /// the values taken, and whether the fixed measurement (three windows) was reached.
        pub(super) ev_first: bool,
        pub(super) ev_mean: Vec<f64>,
        pub(super) ev_h: Vec<f64>,
        pub(super) ev_cross: Vec<f64>,
        pub(super) ev_shift: Vec<usize>,
        pub(super) ev_shift_done: Vec<bool>,
        pub(super) ev_d1d: Vec<f64>,
        pub(super) ev_d2d: Vec<f64>,
        pub(super) ev_fixed_done: bool,
    }
}

/// A pair's response after its dead time (see [`Analysis::onset`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Onset {
    /// Samples from the input's first jump to y_f's crossing of the threshold (fractional).
    pub cross: f64,
    /// The threshold (units of y).
    pub threshold: f64,
    /// |Δu| of the first jump.
    pub amplitude: f64,
    /// The lag (samples from the end of each jump) the measurements moved by.
    pub shift: usize,
    /// Change of dy per unit Δu one and three windows after the onset (NaN: none measured).
    pub r1: f64,
    /// See `r1`.
    pub r2: f64,
    /// Σ Δu² of the jumps measured after the onset.
    pub jumps_uu: f64,
    /// Mean samples from a jump's time to the end of its ramp.
    pub lead: f64,
}

impl Analysis {
    /// Storage for m channels and a dy history of `ring` samples.
    pub fn new(m: usize, ring: usize) -> Self {
        let mm = m * m;
        Analysis {
            m,
            k: 0,
            hist: vec![0.0; m * ring],
            hist_f: vec![0.0; m * ring],
            ring,
            pos: 0,
            last_u: vec![0.0; m],
            prev_yf: vec![0.0; m],
            y0: vec![0.0; m],
            run: 0,
            changes: 0,
            noise_sum: vec![0.0; m],
            noise_n: vec![0; m],
            vs1: vec![0.0; m],
            vs2: vec![0.0; m],
            ev_active: false,
            ev_valid: false,
            ev_input: 0,
            ev_kb: 0,
            ev_kend: 0,
            ev_du: 0.0,
            ev_tw: 0.0,
            ev_w: 0.0,
            ev_base: vec![0.0; m],
            ev_slope: vec![0.0; m],
            ev_d1: vec![0.0; m],
            ev_d2: vec![0.0; m],
            disp_active: false,
            disp_input: 0,
            disp_kb: 0,
            disp_y0: vec![0.0; m],
            disp_min: vec![0.0; mm],
            disp_max: vec![0.0; mm],
            first_du: vec![0.0; m],
            s1: vec![0.0; mm],
            s2: vec![0.0; mm],
            bsum: vec![0.0; mm],
            uu: vec![0.0; m],
            events: vec![0; m],
            s1d: vec![0.0; mm],
            s2d: vec![0.0; mm],
            uud: vec![0.0; mm],
            lead: vec![0.0; m],
            cross: vec![f64::INFINITY; mm],
            thr: vec![0.0; mm],
            shift: vec![0; mm],
            first_amp: vec![0.0; m],
            first_len: vec![0; m],
            ev_first: false,
            ev_mean: vec![0.0; m],
            ev_h: vec![f64::INFINITY; m],
            ev_cross: vec![f64::INFINITY; m],
            ev_shift: vec![0; m],
            ev_shift_done: vec![false; m],
            ev_d1d: vec![0.0; m],
            ev_d2d: vec![0.0; m],
            ev_fixed_done: false,
        }
    }

    /// Whether every vector has the shape [`Analysis::new`] gives it.
    pub fn is_shaped(&self, m: usize, ring: usize) -> bool {
        let mm = m * m;
        self.m == m
            && self.ring == ring
            && self.hist.len() == m * ring
            && self.hist_f.len() == m * ring
            && self.pos < ring.max(1)
            && [
                &self.last_u,
                &self.prev_yf,
                &self.y0,
                &self.noise_sum,
                &self.vs1,
                &self.vs2,
                &self.ev_base,
                &self.ev_slope,
                &self.ev_d1,
                &self.ev_d2,
                &self.disp_y0,
                &self.first_du,
                &self.uu,
                &self.lead,
                &self.first_amp,
                &self.ev_mean,
                &self.ev_h,
                &self.ev_cross,
                &self.ev_d1d,
                &self.ev_d2d,
            ]
            .iter()
            .all(|v| v.len() == m)
            && self.noise_n.len() == m
            && self.events.len() == m
            && self.ev_shift.len() == m
            && self.first_len.len() == m
            && self.ev_shift_done.len() == m
            && [
                &self.disp_min,
                &self.disp_max,
                &self.s1,
                &self.s2,
                &self.bsum,
                &self.s1d,
                &self.s2d,
                &self.uud,
                &self.cross,
                &self.thr,
            ]
            .iter()
            .all(|v| v.len() == mm)
            && self.shift.len() == mm
            && self.ev_input < m.max(1)
            && self.disp_input < m.max(1)
    }

    /// Forget everything (no allocation).
    pub fn reset(&mut self) {
        self.k = 0;
        self.pos = 0;
        self.run = 0;
        self.changes = 0;
        self.ev_active = false;
        self.disp_active = false;
        for v in [
            &mut self.hist,
            &mut self.hist_f,
            &mut self.noise_sum,
            &mut self.vs1,
            &mut self.vs2,
            &mut self.disp_min,
            &mut self.disp_max,
            &mut self.first_du,
            &mut self.s1,
            &mut self.s2,
            &mut self.bsum,
            &mut self.uu,
            &mut self.s1d,
            &mut self.s2d,
            &mut self.uud,
            &mut self.lead,
            &mut self.thr,
            &mut self.first_amp,
        ] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        self.cross.iter_mut().for_each(|x| *x = f64::INFINITY);
        self.noise_n.iter_mut().for_each(|x| *x = 0);
        self.events.iter_mut().for_each(|x| *x = 0);
        self.shift.iter_mut().for_each(|x| *x = 0);
        self.first_len.iter_mut().for_each(|x| *x = 0);
        self.ev_first = false;
        self.ev_fixed_done = false;
    }

    /// The noise std of channel j's dy at rest, from the second differences of the rest
    /// (0 before any).
    pub(super) fn dy_noise(&self, j: usize) -> f64 {
        if self.noise_n[j] > 0 {
            libm::sqrt(self.noise_sum[j] / self.noise_n[j] as f64 / 6.0)
        } else {
            0.0
        }
    }

    /// y_f of channel j `age` samples ago.
    fn f(&self, j: usize, age: usize) -> f64 {
        self.hist_f[j * self.ring + (self.pos + age) % self.ring]
    }

    /// Mean of channel j's y_f over ages `first..=last`.
    fn mean_f(&self, j: usize, first: usize, last: usize) -> f64 {
        (first..=last).map(|age| self.f(j, age)).sum::<f64>() / (last - first + 1) as f64
    }

    /// The onset of the pair (channel j, input i) after input i's first jump, or None when its
    /// y_f never passed the threshold.
    pub fn onset(&self, j: usize, i: usize) -> Option<Onset> {
        let c = j * self.m + i;
        let q = *self.cross.get(c)?;
        q.is_finite().then(|| Onset {
            cross: q,
            threshold: self.thr[c],
            amplitude: self.first_amp[i],
            shift: self.shift[c],
            r1: if self.uud[c] > 0.0 {
                self.s1d[c] / self.uud[c]
            } else {
                f64::NAN
            },
            r2: if self.uud[c] > 0.0 {
                self.s2d[c] / self.uud[c]
            } else {
                f64::NAN
            },
            jumps_uu: self.uud[c],
            lead: if self.uu[i] > 0.0 {
                self.lead[i] / self.uu[i]
            } else {
                0.0
            },
        })
    }

    /// y_f of channel j when the analysis started.
    pub fn y_start(&self, j: usize) -> f64 {
        self.y0[j]
    }

    /// Jumps measured on input i.
    pub fn jumps(&self, i: usize) -> usize {
        self.events[i]
    }

    /// dy of channel j `age` samples ago.
    fn d(&self, j: usize, age: usize) -> f64 {
        self.hist[j * self.ring + (self.pos + age) % self.ring]
    }

    /// Least-squares line through dy of channel j at ages `first..=last`: (value at age
    /// `origin`, slope per sample forward in time).
    fn line(&self, j: usize, first: usize, last: usize, origin: usize) -> (f64, f64) {
        let n = (last - first + 1) as f64;
        let (mut sx, mut sd) = (0.0, 0.0);
        for age in first..=last {
            sx -= age as f64;
            sd += self.d(j, age);
        }
        let (mx, md) = (sx / n, sd / n);
        let (mut sxx, mut sxd) = (0.0, 0.0);
        for age in first..=last {
            let x = -(age as f64) - mx;
            sxx += x * x;
            sxd += x * (self.d(j, age) - md);
        }
        let slope = if sxx > 0.0 { sxd / sxx } else { 0.0 };
        (md + slope * (-(origin as f64) - mx), slope)
    }
}

impl Design {
    /// One sample: `u_prev` was applied over the last interval (it first shows in this y),
    /// `est[j]` = (y_f, dy, ddy) after this sample. No allocation.
    pub fn observe(&self, a: &mut Analysis, u_prev: &[f64], est: &[[f64; 3]]) {
        let m = self.m;
        let ring = a.ring;
        a.pos = (a.pos + ring - 1) % ring;
        for j in 0..m {
            a.hist[j * ring + a.pos] = est[j][1];
            a.hist_f[j * ring + a.pos] = est[j][0];
        }
        let k = a.k;
        if k == 0 {
            for j in 0..m {
                a.y0[j] = est[j][0];
                a.prev_yf[j] = est[j][0];
            }
            a.last_u.copy_from_slice(u_prev);
            a.k = 1;
            return;
        }
        let lmax = self.len.iter().copied().max().unwrap_or(1);
        let (mut changed, mut which) = (0, 0);
        for i in 0..m {
            let tol = 1e-12 * (1.0 + u_prev[i].abs());
            if (u_prev[i] - a.last_u[i]).abs() > tol {
                changed += 1;
                which = i;
            }
        }
        if changed == 0 && a.changes == 0 {
            for j in 0..m {
                let l = self.len[j];
                if k >= 6 * l {
                    let sd = a.d(j, 0) - 2.0 * a.d(j, l) + a.d(j, 2 * l);
                    a.noise_sum[j] += sd * sd;
                    // A virtual jump 3L samples ago, measured as a real one is.
                    let (pre0, pre_s) = a.line(j, 3 * l + 1, 5 * l, 3 * l);
                    let (post0, post_s) = a.line(j, 0, 2 * l, 0);
                    let d1 = post0 - 2.0 * l as f64 * post_s - (pre0 + l as f64 * pre_s);
                    let d2 = post0 - (pre0 + 3.0 * l as f64 * pre_s);
                    a.vs1[j] += d1 * d1;
                    a.vs2[j] += d2 * d2;
                    a.noise_n[j] += 1;
                }
            }
        }
        if changed > 0 {
            let du = u_prev[which] - a.last_u[which];
            let ramp = a.ev_active
                && changed == 1
                && which == a.ev_input
                && k == a.ev_kend + 1
                && du * a.ev_du > 0.0;
            if ramp {
                a.ev_kend = k;
                a.ev_du += du;
                a.ev_tw += du.abs() * (k - 1) as f64;
                a.ev_w += du.abs();
            } else {
                self.finish(a);
                a.changes += 1;
                a.disp_active = false;
                a.ev_active = true;
                a.ev_valid = changed == 1 && a.run > 3 * lmax;
                a.ev_input = which;
                a.ev_kb = k - 1;
                a.ev_kend = k;
                a.ev_du = du;
                a.ev_tw = du.abs() * (k - 1) as f64;
                a.ev_w = du.abs();
                a.ev_fixed_done = false;
                a.ev_first = a.ev_valid && a.first_du[which] == 0.0;
                // The trend before the jump: a line through dy over the last two windows
                // (value at this sample, slope per sample).
                for j in 0..m {
                    let l = self.len[j];
                    let (v, sl) = a.line(j, 1, 2 * l, 0);
                    a.ev_base[j] = v;
                    a.ev_slope[j] = sl;
                    // The onset is looked for after a first jump, from rest, on y_f (which
                    // sums the response, so that a small one shows too): against its mean over
                    // the two windows before, at DETECT times its noise at rest.
                    a.ev_mean[j] = a.mean_f(j, 1, 2 * l);
                    a.ev_h[j] = if a.noise_n[j] > 0 {
                        DETECT * a.dy_noise(j) / self.gain1[j] * self.gain0[j]
                    } else {
                        f64::INFINITY
                    };
                    a.ev_cross[j] = f64::INFINITY;
                    a.ev_shift[j] = if a.ev_first {
                        0
                    } else {
                        a.shift[j * m + which]
                    };
                    a.ev_shift_done[j] = false;
                }
                if a.ev_first {
                    a.first_du[which] = du.signum();
                    a.disp_active = true;
                    a.disp_input = which;
                    a.disp_kb = k - 1;
                    // No trend: extrapolating a noisy dy over a block would swamp the
                    // displacement (the experiment starts from rest).
                    a.disp_y0.copy_from_slice(&a.prev_yf);
                }
            }
            a.run = 0;
        } else {
            a.run += 1;
        }
        if a.disp_active {
            let i = a.disp_input;
            for j in 0..m {
                let dv = est[j][0] - a.disp_y0[j];
                let c = j * m + i;
                a.disp_min[c] = a.disp_min[c].min(dv);
                a.disp_max[c] = a.disp_max[c].max(dv);
            }
        }
        if a.ev_active {
            let lag = k - a.ev_kend;
            for j in 0..m {
                let l = self.len[j];
                if a.ev_first && a.ev_cross[j].is_infinite() {
                    let (now, before) = (
                        (a.f(j, 0) - a.ev_mean[j]).abs(),
                        (a.f(j, 1) - a.ev_mean[j]).abs(),
                    );
                    if now > a.ev_h[j] {
                        let frac = if now > before && before < a.ev_h[j] {
                            (a.ev_h[j] - before) / (now - before)
                        } else {
                            1.0
                        };
                        a.ev_cross[j] = (k - 1) as f64 + frac;
                        a.ev_shift[j] = lag;
                    }
                }
                // One and three windows after the jump (and after the onset), from a line
                // through dy over the last two windows.
                if lag == 3 * l {
                    let (v, sl) = a.line(j, 0, 2 * l, 0);
                    a.ev_d1[j] = v - 2.0 * l as f64 * sl;
                    a.ev_d2[j] = v;
                }
                if lag == 3 * l + a.ev_shift[j] {
                    let (v, sl) = a.line(j, 0, 2 * l, 0);
                    a.ev_d1d[j] = v - 2.0 * l as f64 * sl;
                    a.ev_d2d[j] = v;
                    a.ev_shift_done[j] = true;
                }
            }
            if lag == 3 * lmax {
                a.ev_fixed_done = true;
            }
        }
        a.last_u.copy_from_slice(u_prev);
        for j in 0..m {
            a.prev_yf[j] = est[j][0];
        }
        a.k += 1;
    }

    /// The jump being measured is over (the next change of u, or the end of the record): its
    /// measurements join the sums if its fixed ones were reached; the first jump of an input
    /// also fixes each pair's onset. No allocation.
    pub fn finish(&self, a: &mut Analysis) {
        if !a.ev_active {
            return;
        }
        a.ev_active = false;
        if !(a.ev_valid && a.ev_fixed_done) {
            return;
        }
        let (m, i) = (self.m, a.ev_input);
        let t_step = a.ev_tw / a.ev_w;
        for j in 0..m {
            let c = j * m + i;
            if a.ev_first {
                a.cross[c] = a.ev_cross[j] - t_step;
                a.thr[c] = a.ev_h[j];
                a.shift[c] = if a.ev_cross[j].is_finite() {
                    a.ev_shift[j]
                } else {
                    0
                };
            }
        }
        if a.ev_first {
            a.first_amp[i] = a.ev_du.abs();
            a.first_len[i] = a.k.saturating_sub(a.ev_kb);
        }
        self.accumulate(a, t_step);
    }

    /// Add the completed jump to the sums.
    fn accumulate(&self, a: &mut Analysis, t_step: f64) {
        let (m, i, du) = (self.m, a.ev_input, a.ev_du);
        // The jump happened (on average over a rate-limited ramp) at sample t_step: u_prev of
        // sample k is applied from t_{k-1}.
        // The detection sample, where the trend line's value was taken.
        let kd = (a.ev_kb + 1) as f64;
        for j in 0..m {
            let k1 = (a.ev_kend + self.len[j]) as f64;
            let k2 = (a.ev_kend + 3 * self.len[j]) as f64;
            let d1 = a.ev_d1[j] - a.ev_base[j] - a.ev_slope[j] * (k1 - kd);
            let d2 = a.ev_d2[j] - a.ev_base[j] - a.ev_slope[j] * (k2 - kd);
            let delay = self.delay1[j] / self.ts;
            let (age1, age2) = (k1 - delay - t_step, k2 - delay - t_step);
            let c = j * m + i;
            a.s1[c] += d1 * du;
            a.s2[c] += d2 * du;
            a.bsum[c] += du * du * (age2 / age1.max(1e-9));
            if a.ev_shift_done[j] {
                let sh = a.ev_shift[j] as f64;
                let d1d = a.ev_d1d[j] - a.ev_base[j] - a.ev_slope[j] * (k1 + sh - kd);
                let d2d = a.ev_d2d[j] - a.ev_base[j] - a.ev_slope[j] * (k2 + sh - kd);
                a.s1d[c] += d1d * du;
                a.s2d[c] += d2d * du;
                a.uud[c] += du * du;
            }
        }
        a.lead[i] += du * du * (a.ev_kend as f64 - t_step);
        a.uu[i] += du * du;
        a.events[i] += 1;
    }
}
