//! The measurements of an experiment, from the applied u and the channels' estimates only, and
//! the proposal made from them.

use super::{gains_for, Design, Failure, Proposal, Settings, MIN_SNR};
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

    /// r_max of channel j with an order-n model (no allocation; a frequency sweep).
    pub fn r_max(&self, j: usize, n: usize) -> Option<f64> {
        let d = self.data.get(j)?.get(n.checked_sub(1)?)?.as_ref()?;
        Some(stability::max_gain_ratio(self.form, &d.c, &d.a))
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
        m: usize,
        /// Samples observed.
        k: usize,
        /// History of each channel's dy, ring of `ring` samples: ring[j*len + slot].
        hist: Vec<f64>,
        ring: usize,
        pos: usize,
        /// u of the last sample, y_f of the last sample, y_f of the first.
        last_u: Vec<f64>,
        prev_yf: Vec<f64>,
        y0: Vec<f64>,
        /// Samples since u last changed.
        run: usize,
        /// Changes of u seen.
        changes: usize,
        /// Σ of squared second differences of dy at rest, and their count, per channel.
        noise_sum: Vec<f64>,
        noise_n: Vec<usize>,
        /// Σ of the squared measurements of virtual jumps at rest (one and three windows
        /// after), per channel: the noise of a measurement, correlations included.
        vs1: Vec<f64>,
        vs2: Vec<f64>,
        /// The jump being measured.
        ev_active: bool,
        ev_valid: bool,
        ev_input: usize,
        ev_kb: usize,
        ev_kend: usize,
        ev_du: f64,
        ev_tw: f64,
        ev_w: f64,
        ev_base: Vec<f64>,
        ev_slope: Vec<f64>,
        ev_d1: Vec<f64>,
        ev_d2: Vec<f64>,
        /// The displacement after the first jump of an input.
        disp_active: bool,
        disp_input: usize,
        disp_kb: usize,
        disp_y0: Vec<f64>,
        /// Smallest and largest displacement of y_j after input i's first jump ([j*m + i]).
        disp_min: Vec<f64>,
        disp_max: Vec<f64>,
        /// Sign of each input's first jump (0: none yet).
        first_du: Vec<f64>,
        /// Σ ΔD1·Δu at one and two windows after each jump ([j*m + i]).
        s1: Vec<f64>,
        s2: Vec<f64>,
        /// Σ Δu² times the ratio of the two measurements' ages after the jump ([j*m + i]).
        bsum: Vec<f64>,
        /// Σ Δu² and the number of jumps measured, per input.
        uu: Vec<f64>,
        events: Vec<usize>,
    }
}

impl Analysis {
    /// Storage for m channels and a dy history of `ring` samples.
    pub fn new(m: usize, ring: usize) -> Self {
        let mm = m * m;
        Analysis {
            m,
            k: 0,
            hist: vec![0.0; m * ring],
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
        }
    }

    /// Whether every vector has the shape [`Analysis::new`] gives it.
    pub fn is_shaped(&self, m: usize, ring: usize) -> bool {
        let mm = m * m;
        self.m == m
            && self.ring == ring
            && self.hist.len() == m * ring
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
            ]
            .iter()
            .all(|v| v.len() == m)
            && self.noise_n.len() == m
            && self.events.len() == m
            && [
                &self.disp_min,
                &self.disp_max,
                &self.s1,
                &self.s2,
                &self.bsum,
            ]
            .iter()
            .all(|v| v.len() == mm)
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
        ] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        self.noise_n.iter_mut().for_each(|x| *x = 0);
        self.events.iter_mut().for_each(|x| *x = 0);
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
                // The trend before the jump: a line through dy over the last two windows
                // (value at this sample, slope per sample).
                for j in 0..m {
                    let (v, sl) = a.line(j, 1, 2 * self.len[j], 0);
                    a.ev_base[j] = v;
                    a.ev_slope[j] = sl;
                }
                if a.ev_valid && a.first_du[which] == 0.0 {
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
            // One and three windows after the jump, from a line through dy over the last two
            // windows.
            for j in 0..m {
                let l = self.len[j];
                if lag == 3 * l {
                    let (v, sl) = a.line(j, 0, 2 * l, 0);
                    a.ev_d1[j] = v - 2.0 * l as f64 * sl;
                    a.ev_d2[j] = v;
                }
            }
            if lag == 3 * lmax {
                a.ev_active = false;
                if a.ev_valid {
                    self.accumulate(a);
                }
            }
        }
        a.last_u.copy_from_slice(u_prev);
        for j in 0..m {
            a.prev_yf[j] = est[j][0];
        }
        a.k += 1;
    }

    /// Add the completed jump to the sums.
    fn accumulate(&self, a: &mut Analysis) {
        let (m, i, du) = (self.m, a.ev_input, a.ev_du);
        // The jump happened (on average over a rate-limited ramp) at sample ts_k: u_prev of
        // sample k is applied from t_{k-1}.
        let t_step = a.ev_tw / a.ev_w;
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
        }
        a.uu[i] += du * du;
        a.events[i] += 1;
    }

    /// The proposal from the measurements, or why there is none. Uses `margins` for r_max at
    /// the configured windows. No allocation (but a frequency sweep per channel).
    pub fn conclude(
        &self,
        settings: &Settings,
        a: &Analysis,
        margins: &Margins,
        p: &mut Proposal,
    ) -> Result<(), Failure> {
        let m = self.m;
        let lmax = self.len.iter().copied().max().unwrap_or(1);
        for j in 0..m {
            if a.noise_n[j] < NOISE_SAMPLES {
                return Err(Failure::NoRest {
                    samples: a.noise_n[j],
                    needed: 6 * lmax + NOISE_SAMPLES,
                });
            }
        }
        // The relative degree of each response (0: none measured).
        let mut degrees = [0usize; 256];
        for j in 0..m {
            let n_rest = a.noise_n[j] as f64;
            let sigma_d = libm::sqrt(a.noise_sum[j] / n_rest / 6.0);
            let (noise1, noise2) = (libm::sqrt(a.vs1[j] / n_rest), libm::sqrt(a.vs2[j] / n_rest));
            p.noise[j] = sigma_d / self.gain1[j];
            let (mut order, mut best_snr) = (usize::MAX, 0.0f64);
            for i in 0..m {
                let c = j * m + i;
                p.alpha_measured[c] = 0.0;
                if a.uu[i] <= 0.0 {
                    continue;
                }
                let (r1, r2) = (a.s1[c] / a.uu[i], a.s2[c] / a.uu[i]);
                let sr1 = noise1 / libm::sqrt(a.uu[i]);
                let sr2 = noise2 / libm::sqrt(a.uu[i]);
                let (snr1, snr2) = (r1.abs() / sr1.max(1e-300), r2.abs() / sr2.max(1e-300));
                best_snr = best_snr.max(snr1).max(snr2);
                if snr1.max(snr2) < MIN_SNR {
                    continue;
                }
                let degree = relative_degree(r1, r2, a.bsum[c] / a.uu[i], snr1);
                // Keep the entry's estimate for its own degree; the row keeps the lowest.
                p.alpha_measured[c] = match degree {
                    1 => r1,
                    2 => (r2 - r1) / (2.0 * self.len[j] as f64 * self.ts),
                    _ => 0.0,
                };
                order = order.min(degree);
                degrees[c] = degree;
            }
            if order == usize::MAX {
                return Err(Failure::NoResponse {
                    channel: j,
                    snr: best_snr,
                });
            }
            if order > 2 {
                return Err(Failure::RelativeDegree { channel: j });
            }
            p.order[j] = order;
            for i in 0..m {
                let c = j * m + i;
                if degrees[c] != order {
                    p.alpha_measured[c] = 0.0;
                }
            }
        }
        // Non-minimum phase: after the first jump of u_i, y_j went against its initial response.
        for j in 0..m {
            let sigma_f = p.noise[j] * self.gain0[j];
            for i in 0..m {
                let c = j * m + i;
                let dir = p.alpha_measured[c] * a.first_du[i];
                if dir == 0.0 {
                    continue;
                }
                let (wrong, right) = if dir > 0.0 {
                    (-a.disp_min[c], a.disp_max[c])
                } else {
                    (a.disp_max[c], -a.disp_min[c])
                };
                if wrong > (6.0 * sigma_f).max(0.25 * right) {
                    return Err(Failure::WrongDirection {
                        channel: j,
                        input: i,
                        wrong,
                        right,
                    });
                }
            }
        }
        if !well_conditioned(&p.alpha_measured, m) {
            return Err(Failure::Singular);
        }
        for j in 0..m {
            let n = p.order[j];
            let r_max = margins.r_max(j, n).filter(|r| r.is_finite() && *r > 0.0);
            let Some(r_max) = r_max else {
                return Err(Failure::Settings(alloc::format!(
                    "channel {}: the configured window is too short for an order-{n} estimator; lengthen it",
                    j + 1
                )));
            };
            let scale = self.margin_rule / r_max;
            for i in 0..m {
                p.alpha[j * m + i] = p.alpha_measured[j * m + i] * scale;
            }
            p.r_max[j] = r_max;
            p.window[j] = self.window[j];
            let jj = j * m + j;
            p.margin[j] = if p.alpha_measured[jj] != 0.0 {
                r_max * (p.alpha[jj] / p.alpha_measured[jj]).abs()
            } else {
                self.margin_rule
            };
            // The dominant input of the channel: the largest response to its amplitude.
            let dom = (0..m)
                .max_by(|&x, &y| {
                    let fx = (p.alpha_measured[j * m + x] * settings.amplitude[x]).abs();
                    let fy = (p.alpha_measured[j * m + y] * settings.amplitude[y]).abs();
                    fx.total_cmp(&fy)
                })
                .unwrap_or(j);
            let gain = margins.noise_gain(j, n).unwrap_or(self.gain1[j]);
            let u_noise = p.noise[j] * gain / p.alpha[j * m + dom].abs();
            p.u_noise[j] = u_noise;
            // u's noise through F falls like L^-(n + 3/2) with the window L (noise gain
            // L^-(n + 1/2), r_max and hence 1/α like 1/L): the shortest window that keeps it
            // below the amplitude.
            let l0 = self.len[j] as f64;
            let grow = libm::pow(u_noise / settings.amplitude[dom], 1.0 / (n as f64 + 1.5));
            let l_min = (2 * n + 3) as f64;
            let l = libm::ceil((l0 * grow).max(l_min));
            if l > MAX_WINDOW_GROWTH * l0 {
                return Err(Failure::NoiseTooLarge {
                    channel: j,
                    noise: p.noise[j],
                    window: l * self.ts,
                });
            }
            p.window_advice[j] = seconds(l, self.ts);
            let (kp, ki, kd) = gains_for(n, settings.time_constant[j]);
            p.kp[j] = kp;
            p.ki[j] = ki;
            p.kd[j] = kd;
        }
        Ok(())
    }
}

/// The relative degree of one response from the change of dy one window (r1) and two windows
/// (r2) after the jump; `b` is the ratio of their ages since the jump. A jump of y' keeps dy
/// constant (r2/r1 ≈ 1), a jump of y'' makes it grow like the age (≈ b), of y''' like its
/// square (≈ b²).
fn relative_degree(r1: f64, r2: f64, b: f64, snr1: f64) -> usize {
    let rho = r2 / r1;
    if rho > 0.0 && rho.is_finite() && b > 1.0 {
        let q = libm::log(rho) / libm::log(b);
        if q < 0.5 {
            1
        } else if q < 1.5 {
            2
        } else {
            3
        }
    } else if snr1 >= MIN_SNR {
        1
    } else {
        3
    }
}

/// LU with partial pivoting on a copy (stack storage, m <= 16): the smallest pivot over the
/// largest must exceed 1e-8.
fn well_conditioned(a: &[f64], m: usize) -> bool {
    let mut lu = [0.0f64; 256];
    if m == 0 || m > 16 || a.len() != m * m {
        return false;
    }
    lu[..m * m].copy_from_slice(a);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..m {
        let mut piv = k;
        for r in k + 1..m {
            if lu[r * m + k].abs() > lu[piv * m + k].abs() {
                piv = r;
            }
        }
        if piv != k {
            for c in 0..m {
                lu.swap(k * m + c, piv * m + c);
            }
        }
        let d = lu[k * m + k];
        lo = lo.min(d.abs());
        hi = hi.max(d.abs());
        if d == 0.0 {
            return false;
        }
        for r in k + 1..m {
            let f = lu[r * m + k] / d;
            for c in k..m {
                lu[r * m + c] -= f * lu[k * m + c];
            }
        }
    }
    hi > 0.0 && lo / hi > 1e-8
}

/// `l` samples of `ts` as a user writes the time (14 × 0.1 s is 1.4 s, not
/// 1.4000000000000001 s): rounded to 12 significant digits, far below a sample.
fn seconds(l: f64, ts: f64) -> f64 {
    let t = l * ts;
    if !(t.is_finite() && t > 0.0) {
        return t;
    }
    let scale = libm::pow(10.0, 12.0 - libm::ceil(libm::log10(t)));
    libm::round(t * scale) / scale
}

#[cfg(test)]
mod tests {
    use super::seconds;

    #[test]
    fn an_advised_window_is_a_whole_number_of_samples_written_as_a_user_would() {
        assert_eq!(seconds(14.0, 0.1), 1.4);
        assert_eq!(seconds(7.0, 0.01), 0.07);
        assert_eq!(seconds(3.0, 0.1), 0.3);
        assert_eq!(seconds(123.0, 1e-4), 0.0123);
        assert_ne!(14.0 * 0.1, 1.4); // what it replaces
                                     // The taps are unchanged: the rounding is far below a sample.
        for (l, ts) in [(14.0, 0.1), (7.0, 0.01), (1001.0, 1e-3), (9.0, 0.0333)] {
            assert_eq!(libm::round(seconds(l, ts) / ts), l);
        }
    }
}
