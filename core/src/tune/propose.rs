//! The proposal made from an experiment's measurements ([`Analysis`]): the order and the
//! high-frequency gains of each channel, measured after its dead time, the diagnosis when there
//! is no proposal, and the settings proposed, checked in closed loop on the identified model.

use super::analysis::{Analysis, Margins, Onset, MAX_WINDOW_GROWTH, NOISE_SAMPLES};
use super::{deadtime, verify, Design, Failure, Proposal, Settings, MIN_SNR};
use crate::controller::stability;

/// How much slower each try of the closed-loop check makes a channel that failed it.
pub const SLOWER: f64 = 1.5;
/// Times a channel may be slowed down before the proposal is refused (×1.5¹⁴ ≈ ×290).
pub const SLOW_STEPS: usize = 14;

/// A channel's dead time, from its earliest onset (samples): θ, its uncertainty, the lag or
/// damping T after it, the gain that hid, and the order it was timed for (0: none).
#[derive(Clone, Copy, Debug)]
struct RowDead {
    theta: f64,
    sd: f64,
    lag: f64,
    gain: f64,
    order: usize,
}

impl Default for RowDead {
    fn default() -> Self {
        RowDead {
            theta: 0.0,
            sd: 0.0,
            lag: 0.0,
            gain: 1.0,
            order: 0,
        }
    }
}

impl Design {
    /// The proposal from the measurements, or why there is none. Uses `margins` for r_max at
    /// the configured windows. Allocates (the closed-loop check builds controllers): once per
    /// experiment.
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
            let (noise1, noise2) = (libm::sqrt(a.vs1[j] / n_rest), libm::sqrt(a.vs2[j] / n_rest));
            p.noise[j] = a.dy_noise(j) / self.gain1[j];
            let snr = |r1: f64, r2: f64, uu: f64| {
                let (sr1, sr2) = (noise1 / libm::sqrt(uu), noise2 / libm::sqrt(uu));
                (r1.abs() / sr1.max(1e-300), r2.abs() / sr2.max(1e-300))
            };
            // The channel's dead time: the earliest onset of a response measured after it.
            let (mut dead, mut too_late) = (None::<RowDead>, None::<(usize, f64)>);
            for i in 0..m {
                let Some(o) = a.onset(j, i) else { continue };
                if o.jumps_uu <= 0.0 {
                    too_late = Some((i, o.cross));
                    continue;
                }
                let (snr1, snr2) = snr(o.r1, o.r2, o.jumps_uu);
                if snr1.max(snr2) < MIN_SNR {
                    continue;
                }
                let degree = relative_degree(o.r1, o.r2, self.onset_age_ratio(j, &o), snr1);
                let n = degree.min(2);
                let (theta, sd, lag, gain) = self.timed(j, n, &o);
                // The gain the onset is timed with is measured too (r1, r2, each within its noise
                // over √ΣΔu²): the crossing moves with it, most for an order-2 response
                // (∝ gain^(−1/2)) whose damping correction divides by r2 − r1.
                let (sr1, sr2) = (
                    noise1 / libm::sqrt(o.jumps_uu),
                    noise2 / libm::sqrt(o.jumps_uu),
                );
                let moved = |o1: Onset| {
                    let (t1, ..) = self.timed(j, n, &o1);
                    (t1 - theta).abs()
                };
                let by_r = |r1: f64, r2: f64| {
                    let (a, b) = (
                        Onset { r1, r2, ..o },
                        Onset {
                            r1: 2.0 * o.r1 - r1,
                            r2: 2.0 * o.r2 - r2,
                            ..o
                        },
                    );
                    moved(a).max(moved(b))
                };
                let (d1, d2) = (by_r(o.r1 + sr1, o.r2), by_r(o.r1, o.r2 + sr2));
                let sd = libm::sqrt(sd * sd + d1 * d1 + d2 * d2);
                match dead {
                    Some(d) if d.theta <= theta => {}
                    _ => {
                        dead = Some(RowDead {
                            theta,
                            sd,
                            lag,
                            gain,
                            order: n,
                        })
                    }
                }
            }
            if let (None, Some((i, cross))) = (dead, too_late) {
                let l = self.len[j] as f64;
                return Err(Failure::DeadTimeTooLong {
                    channel: j,
                    input: i,
                    dead_time: ((cross - l).max(0.0)) * self.ts,
                    tau_needed: 2.0 * (cross + 3.0 * l + 3.0) * self.ts,
                });
            }
            // Below a sample, or within three times its uncertainty, there is no dead time to speak
            // of: the measurements one and three windows after each jump stand as they are.
            let delayed = dead.filter(|d| d.theta >= 1.0 && d.theta > 3.0 * d.sd);
            let d = delayed.unwrap_or_default();
            p.dead_time[j] = d.theta * self.ts;
            p.dead_time_sd[j] = d.sd * self.ts;
            let (mut order, mut best_snr, mut own_snr) = (usize::MAX, 0.0f64, 0.0f64);
            for i in 0..m {
                let c = j * m + i;
                p.alpha_measured[c] = 0.0;
                let onset = a.onset(j, i).filter(|_| delayed.is_some());
                let (r1, r2, uu, b) = match onset {
                    Some(o) => (o.r1, o.r2, o.jumps_uu, self.onset_age_ratio(j, &o)),
                    None if a.uu[i] > 0.0 => (
                        a.s1[c] / a.uu[i],
                        a.s2[c] / a.uu[i],
                        a.uu[i],
                        a.bsum[c] / a.uu[i],
                    ),
                    None => continue,
                };
                if uu <= 0.0 {
                    continue;
                }
                let (snr1, snr2) = snr(r1, r2, uu);
                best_snr = best_snr.max(snr1).max(snr2);
                if i == j {
                    own_snr = snr1.max(snr2);
                }
                if snr1.max(snr2) < MIN_SNR {
                    continue;
                }
                let degree = relative_degree(r1, r2, b, snr1);
                // Keep the entry's estimate for its own degree; the row keeps the lowest.
                p.alpha_measured[c] = if degree <= 2 {
                    self.alpha_of(j, degree, r1, r2)
                } else {
                    0.0
                };
                order = order.min(degree);
                degrees[c] = degree;
            }
            if order == usize::MAX {
                return Err(Failure::NoResponse {
                    channel: j,
                    snr: best_snr,
                    own_snr,
                    amplitude: settings.amplitude[j],
                });
            }
            if order > 2 {
                return Err(Failure::RelativeDegree { channel: j });
            }
            p.order[j] = order;
            (p.lag[j], p.lag_gain[j]) = if order == d.order {
                (d.lag * self.ts, d.gain)
            } else {
                (0.0, 1.0)
            };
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
        // A response that y_f did not show within the block after the input's first jump, although
        // its measured size would have moved y_f far past the threshold there: it came later, a
        // dead time longer than the experiment sees.
        for j in 0..m {
            for i in 0..m {
                let c = j * m + i;
                let (alpha, len) = (p.alpha_measured[c], a.first_len[i]);
                if alpha == 0.0 || len == 0 || a.onset(j, i).is_some() {
                    continue;
                }
                let t = len as f64 * self.ts;
                let n = p.order[j] as f64;
                let expected = (alpha * a.first_amp[i]).abs() * libm::pow(t, n) / n;
                let moved = a.disp_max[c].max(-a.disp_min[c]);
                if expected > 4.0 * a.thr[c] && moved < 0.25 * expected {
                    return Err(Failure::DeadTimeTooLong {
                        channel: j,
                        input: i,
                        dead_time: t,
                        tau_needed: 2.0 * (t + 4.0 * self.len[j] as f64 * self.ts),
                    });
                }
            }
        }
        if !well_conditioned(&p.alpha_measured, m) {
            return Err(Failure::Singular);
        }
        for j in 0..m {
            let n = p.order[j];
            let dead = stability::dead_samples(p.dead_time_high(j), self.ts);
            let r_max = margins
                .r_max(j, n, dead)
                .filter(|r| r.is_finite() && *r > 0.0);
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
            p.time_constant_asked[j] = settings.time_constant[j];
        }
        slowed_down(&self.cfg, p, false).map(|_| ())
    }

    /// A pair's dead time (samples), its crossing's uncertainty (samples), and the lag and gain
    /// that followed its onset, for a degree-n response: what followed the onset (a lag, a
    /// damping) made the measured gain smaller than the jump's own, which times the onset, so
    /// it is timed again with the jump's gain.
    fn timed(&self, j: usize, n: usize, o: &Onset) -> (f64, f64, f64, f64) {
        let alpha = self.alpha_of(j, n, o.r1, o.r2);
        let (theta, sd) = deadtime::estimate(&self.templates[j], n, o, alpha);
        let (lag, gain) = self.onset_lag(j, o, theta, n);
        let (theta, sd) = if gain > 1.0 {
            deadtime::estimate(&self.templates[j], n, o, alpha * gain)
        } else {
            (theta, sd)
        };
        (theta, sd, lag, gain)
    }

    /// dy's change per unit u one and three windows after a jump (r1, r2) as the high-frequency
    /// gain of a degree-n response (units of y^(n) per unit u).
    fn alpha_of(&self, j: usize, n: usize, r1: f64, r2: f64) -> f64 {
        if n == 1 {
            r1
        } else {
            (r2 - r1) / (2.0 * self.len[j] as f64 * self.ts)
        }
    }

    /// The ratio of the ages since the onset of a pair's two measurements after it, as a
    /// degree-2 response would have them (the onset timed for that degree).
    fn onset_age_ratio(&self, j: usize, o: &Onset) -> f64 {
        let l = self.len[j] as f64;
        let (theta, _) =
            deadtime::estimate(&self.templates[j], 2, o, self.alpha_of(j, 2, o.r1, o.r2));
        let age1 = o.lead + o.shift as f64 + l - self.delay1[j] / self.ts - theta;
        (age1 + 2.0 * l) / age1.max(1e-9)
    }

    /// The time constant T (samples) of what follows the jump of y^(n) after the onset θ, from
    /// dy between its two measurements, (1 − e^(−a₁/T))⁻¹(1 − e^(−a₂/T)) = r2/r1 at their ages
    /// a₁, a₂ since θ: n = 1, a lag behind y' (dy still rising; 0: none); n = 2, the damping
    /// y'' = α u − y'/T (dy growing slower than its age; 0: none). With the factor the jump's own
    /// gain exceeds the measured one by: n = 1, y' tends to r1/(1 − e^(−a₁/T)); n = 2, the slope
    /// (r2 − r1)/2L is α T (e^(−a₁/T) − e^(−a₂/T))/2L.
    fn onset_lag(&self, j: usize, o: &Onset, theta: f64, n: usize) -> (f64, f64) {
        let l = self.len[j] as f64;
        let a1 = o.lead + o.shift as f64 + l - self.delay1[j] / self.ts - theta;
        let (a2, rho) = (a1 + 2.0 * l, o.r2 / o.r1);
        if !(a1 > 0.0 && rho > 1.0 && rho.is_finite()) {
            return (0.0, 1.0);
        }
        if rho >= a2 / a1 {
            return if n == 1 {
                (a2, 1.0 / (1.0 - libm::exp(-a1 / a2)))
            } else {
                (0.0, 1.0)
            };
        }
        let ratio = |t: f64| (1.0 - libm::exp(-a2 / t)) / (1.0 - libm::exp(-a1 / t));
        let (mut lo, mut hi) = (1e-3 * a1, 1e4 * a2);
        for _ in 0..100 {
            let mid = libm::sqrt(lo * hi);
            if ratio(mid) < rho {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t = libm::sqrt(lo * hi);
        let gain = if n == 1 {
            1.0 / (1.0 - libm::exp(-a1 / t))
        } else {
            2.0 * l / (t * (libm::exp(-a1 / t) - libm::exp(-a2 / t)))
        };
        (t, gain.clamp(1.0, 100.0))
    }
}

/// The configuration `cfg` with proposal `p` in it ([`super::offline::tuned_config`], the advised
/// windows when `advised`), simulated in closed loop on the identified model ([`verify`]) from
/// the requested τ (or the dead time's, if slower); a channel that is not stable and well damped
/// there is slowed down by [`SLOWER`] at a time, up to [`SLOW_STEPS`] times, else refused. This
/// also catches gains too fast for the sampling period or for the estimator's lag, dead time or
/// not. `p`'s gains and τ are those of the configuration returned.
pub fn slowed_down(
    cfg: &crate::controller::ControllerConfig,
    p: &mut Proposal,
    advised: bool,
) -> Result<crate::controller::Validated, Failure> {
    let ts = cfg.design_period();
    for j in 0..p.order.len() {
        let tau =
            p.time_constant_asked[j].max(deadtime::fastest_tau(p.order[j], p.dead_time_high(j)));
        p.set_time_constant(j, tau);
    }
    let (model, high) = verify::Model::of(p, ts);
    let mut tries = alloc::vec![0usize; p.order.len()];
    loop {
        let tuned = super::offline::tuned_config(cfg, p, advised)
            .map_err(|e| Failure::Settings(alloc::format!("{e}")))?;
        match verify::verify(&tuned, &model, &high, &p.time_constant) {
            Ok(()) => return Ok(tuned),
            // Beyond the check's horizon (10 τ within MAX_SAMPLES) slowing down cannot show more.
            Err((j, why))
                if tries[j] >= SLOW_STEPS
                    || 10.0 * p.time_constant[j] * SLOWER / ts > verify::MAX_SAMPLES as f64 =>
            {
                return Err(Failure::NotShownStable {
                    channel: j,
                    dead_time: p.dead_time[j],
                    tau: p.time_constant[j],
                    why,
                })
            }
            Err((j, _)) => {
                p.set_time_constant(j, p.time_constant[j] * SLOWER);
                tries[j] += 1;
            }
        }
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
