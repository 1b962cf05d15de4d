//! One sample of the controller: the sample's checks (lengths, finiteness), the step itself
//! (reference, estimation, mode, bad-sample hold, undo record) and the computation of u from
//! the intelligent PID with the limits and the anti-windup.

use super::{
    AntiWindup, Controller, ControllerError, ErrorFrom, Mode, Reference, Sample, StepStatus,
};

impl Controller {
    fn check_len(what: &'static str, s: &[f64], m: usize) -> Result<(), ControllerError> {
        if s.len() == m {
            Ok(())
        } else {
            Err(ControllerError::Dimension {
                what,
                len: s.len(),
                expected: m,
            })
        }
    }

    /// Refuse a sample whose slices have the wrong length or whose reference, applied input or
    /// time is not finite.
    fn check_sample(&self, s: &Sample) -> Result<(), ControllerError> {
        let m = self.design.m;
        Self::check_len("y", s.y, m)?;
        match s.reference {
            Reference::External { y, dy, ddy } => {
                Self::check_len("y_ref", y, m)?;
                Self::check_len("dy_ref", dy, m)?;
                Self::check_len("ddy_ref", ddy, m)?;
                if y.iter().chain(dy).chain(ddy).any(|v| !v.is_finite()) {
                    return Err(ControllerError::NonFiniteInput("y_ref/dy_ref/ddy_ref"));
                }
            }
            Reference::Setpoint(sp) => {
                Self::check_len("setpoint", sp, m)?;
                if sp.iter().any(|v| !v.is_finite()) {
                    return Err(ControllerError::NonFiniteInput("setpoint"));
                }
            }
        }
        if let Some(ua) = s.u_applied {
            Self::check_len("u_applied", ua, m)?;
            if ua.iter().any(|v| !v.is_finite()) {
                return Err(ControllerError::NonFiniteInput("u_applied"));
            }
        }
        if !s.t.is_finite() {
            return Err(ControllerError::NonFiniteInput("time"));
        }
        Ok(())
    }

    /// Process one sample; returns whether it was normal or held. On error nothing changes.
    pub fn step(&mut self, s: &Sample) -> Result<StepStatus, ControllerError> {
        self.check_sample(s)?;
        if self.tune_engaged() {
            self.tune_boundary();
        }
        self.scratch.mode = self.effective_mode();
        if self.applied.pending {
            self.apply_alpha()?;
        }
        let (d, t) = (&self.design, &self.tunables);
        let m = d.m;
        let (st, rings) = (&mut self.state.head, &mut self.state.rings);
        let bad = s.y.iter().any(|v| !v.is_finite());
        if bad {
            if st.bad_count + 1 >= d.cfg.bad_sample_limit {
                st.bad_count += 1;
                return Err(ControllerError::TooManyBadSamples {
                    count: st.bad_count,
                });
            }
            st.bad_count += 1;
        } else {
            st.bad_count = 0;
            st.last_good_y.copy_from_slice(s.y);
        }
        let dt = if st.last_t.is_finite() {
            (s.t - st.last_t).max(0.0)
        } else {
            d.ts
        };
        st.last_t = s.t;
        // What the plant received over the last interval.
        st.u_last.copy_from_slice(s.u_applied.unwrap_or(&st.u));
        // Estimation: a bad sample is replaced by the last good one so the time base stays uniform.
        let first_bad = st.samples == 0 && bad;
        let (y_rings, u_rings) = rings.split_at_mut(d.y_est.len());
        for ((((design, est), ring), e3), &good) in d
            .y_est
            .iter()
            .zip(&mut st.y_est)
            .zip(y_rings)
            .zip(&mut st.est)
            .zip(&st.last_good_y)
        {
            design
                .push_parts(est, ring, if first_bad { 0.0 } else { good })
                .map_err(|_| ControllerError::NonFiniteInput("y"))?;
            let at = |n: usize| est.estimates().get(n).copied().unwrap_or(0.0);
            *e3 = [at(0), at(1), at(2)];
        }
        for (k, ((design, est), ring)) in d.u_est.iter().zip(&mut st.u_est).zip(u_rings).enumerate()
        {
            let _ = design.push_parts(est, ring, st.u_last[k % m]);
        }
        // Reference; `moving`: some y*, y*' or y*'' is not at rest (for the runaway watch).
        let mut moving = false;
        let mut set_ref = |r: &mut [f64; 3], new: [f64; 3]| {
            moving |= *r != new || new[1] != 0.0 || new[2] != 0.0;
            *r = new;
        };
        match s.reference {
            Reference::External { y, dy, ddy } => {
                for (j, r) in st.refs.iter_mut().enumerate() {
                    set_ref(r, [y[j], dy[j], ddy[j]]);
                }
            }
            Reference::Setpoint(sp) => {
                for (j, (r, g)) in st.refs.iter_mut().zip(&mut st.transitions).enumerate() {
                    let duration = t.transition_time[j];
                    g.set_setpoint(sp[j], s.t, duration);
                    let v = g.eval(s.t, duration);
                    set_ref(r, [v[0], v[1], v[2]]);
                }
            }
        }
        // F_j = [y^(n)]_e - Σ_i α_ji u_i (held, or smoothed) - β_j. The loops below run over
        // slices cut to exactly m first, so that the compiler can drop the per-element checks.
        {
            let (alpha, u_last) = (&self.applied.alpha[..m * m], &st.u_last[..m]);
            let (f, est, gains, order) =
                (&mut st.f[..m], &st.est[..m], &t.gains[..m], &d.order[..m]);
            let smoothed = !st.u_est.is_empty();
            for j in 0..m {
                let row = &alpha[j * m..j * m + m];
                let mut au = 0.0;
                for i in 0..m {
                    let ui = if smoothed {
                        st.u_est[j * m + i].estimates()[0]
                    } else {
                        u_last[i]
                    };
                    au += row[i] * ui;
                }
                f[j] = est[j][order[j]] - au - gains[j].beta;
            }
        }
        st.samples += 1;
        if self.scratch.mode == Mode::Tune {
            self.tune_sample(!bad);
        }
        let (d, t, st) = (&self.design, &self.tunables, &mut self.state.head);
        if bad {
            // Hold u; integrators frozen.
            return Ok(StepStatus::BadSampleHeld);
        }
        let classical = self.scratch.mode == Mode::ClassicalPid;
        let sc = &mut self.scratch;
        {
            let raw = d.cfg.error_from == ErrorFrom::Raw;
            let (e, de, refs, est, y) = (
                &mut sc.e[..m],
                &mut sc.de[..m],
                &st.refs[..m],
                &st.est[..m],
                &s.y[..m],
            );
            for j in 0..m {
                let measured = if raw { y[j] } else { est[j][0] };
                e[j] = refs[j][0] - measured;
                de[j] = refs[j][1] - est[j][1];
            }
            // The integrators advance into `integ_try` (swapped in below), so that conditional
            // integration can go back to the old value without keeping a copy.
            let (next, now, gains) = (&mut sc.integ_try[..m], &st.integ[..m], &t.gains[..m]);
            for j in 0..m {
                next[j] = now[j] + gains[j].ki * e[j] * d.ts;
            }
        }
        core::mem::swap(&mut st.integ, &mut sc.integ_try);
        let clamped = self.compute_u(classical, dt);
        let (d, t, a) = (&self.design, &self.tunables, &self.applied);
        let (st, sc) = (&mut self.state.head, &self.scratch);
        if !matches!(sc.mode, Mode::Manual | Mode::Tune) {
            match d.cfg.anti_windup {
                AntiWindup::None => {}
                // Nothing clamped: no integrator pushes into a limit (u = u_unc everywhere).
                AntiWindup::Conditional if !clamped => {}
                AntiWindup::Conditional => {
                    let mut frozen = false;
                    for j in 0..m {
                        let push = t.gains[j].ki * sc.e[j];
                        for i in 0..m {
                            let dir = a.inv[i * m + j] * push;
                            let over = sc.u_unc[i] > st.u[i] && dir > 0.0;
                            let under = sc.u_unc[i] < st.u[i] && dir < 0.0;
                            if over || under {
                                st.integ[j] = sc.integ_try[j];
                                frozen = true;
                            }
                        }
                    }
                    if frozen {
                        self.compute_u(classical, dt);
                    }
                }
                AntiWindup::BackCalculation => {
                    for j in 0..m {
                        if t.gains[j].ki != 0.0 {
                            let excess: f64 = (0..m)
                                .map(|i| a.alpha[j * m + i] * (st.u[i] - sc.u_unc[i]))
                                .sum();
                            st.integ[j] += d.ts / t.tracking_time[j] * excess;
                        }
                    }
                }
            }
        } else {
            // Bumpless return: integrators (where K_I ≠ 0) track what the manual u implies.
            for j in 0..m {
                if t.gains[j].ki != 0.0 {
                    let au: f64 = (0..m).map(|i| a.alpha[j * m + i] * st.u[i]).sum();
                    st.integ[j] += au - sc.v[j];
                }
            }
        }
        self.watch_runaway(s.t, moving);
        Ok(StepStatus::Ok)
    }

    /// v = feedforward - F - β + PID (or PID alone in classical mode); u = clamp(α⁻¹ v).
    /// Returns whether a limit or the rate changed some u_i (u ≠ u_unc).
    fn compute_u(&mut self, classical: bool, dt: f64) -> bool {
        let (t, st, sc) = (&self.tunables, &mut self.state.head, &mut self.scratch);
        let tune = &self.state.tune;
        let m = self.design.m;
        {
            let (v, gains, order, e, de, integ, refs, f) = (
                &mut sc.v[..m],
                &t.gains[..m],
                &self.design.order[..m],
                &sc.e[..m],
                &sc.de[..m],
                &st.integ[..m],
                &st.refs[..m],
                &st.f[..m],
            );
            for j in 0..m {
                let g = gains[j];
                let pid = g.kp * e[j] + integ[j] + g.kd * de[j];
                v[j] = if classical {
                    pid
                } else {
                    refs[j][order[j]] - f[j] - g.beta + pid
                };
            }
        }
        if sc.mode == Mode::Manual {
            sc.u_unc.copy_from_slice(&t.manual);
        } else if sc.mode == Mode::Tune {
            for ((u, man), off) in sc.u_unc.iter_mut().zip(&t.manual).zip(&tune.offset) {
                *u = man + off;
            }
        } else {
            self.applied.factored.solve(&sc.v, &mut sc.u_unc);
        }
        let mut clamped = false;
        let (u, u_unc, limits, u_last) = (
            &mut st.u[..m],
            &sc.u_unc[..m],
            &t.limits[..m],
            &st.u_last[..m],
        );
        for i in 0..m {
            let l = limits[i];
            let mut x = u_unc[i];
            if !x.is_finite() {
                x = u_last[i];
            }
            // max/min rather than clamp: they cannot panic, whatever the limits hold. An
            // infinite rate_max gives an infinite (or, with dt = 0, NaN) step: no rate limit.
            if l.rate_max.is_finite() {
                let step = l.rate_max * dt;
                if step.is_finite() && step >= 0.0 {
                    x = x.max(u_last[i] - step).min(u_last[i] + step);
                }
            }
            let x = x.max(l.u_min).min(l.u_max);
            clamped |= x != u_unc[i];
            u[i] = x;
        }
        clamped
    }
}
