//! A linear plant of any size with an input dead time:
//!
//! ```text
//! x' = A x + B u(t − θ),   y = C x
//! ```
//!
//! **Discretisation.** As for the paper's plant ([`crate::linear`]): for a step `h` with the
//! input held, `x <- Ad x + Bd u` with `[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] h)`, exact,
//! cached for the last `h` (bit for bit).
//!
//! **Dead time.** θ is a whole number k of communication steps: the input applied during a step
//! is the one taken k steps earlier (a queue of held inputs), and before the start the first one
//! taken was held. A θ that is not whole steps of the step length, or a step length that
//! changes while inputs wait in the queue, is refused by [`Lti::check_step`] with the reason.

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::{check_step_args, ParamError, Plant};

/// Parameters of [`Lti`]: the `[lti]` section of a plant TOML.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LtiParams {
    /// The FMU's model name and identifier (letters, digits, `_`; e.g. `FirstOrderDeadTime`).
    pub name: String,
    /// One line on what the plant is (the FMU's description).
    #[serde(default)]
    pub description: String,
    /// State matrix A (n × n), as rows.
    pub a: Vec<Vec<f64>>,
    /// Input matrix B (n × m), as rows.
    pub b: Vec<Vec<f64>>,
    /// Output matrix C (p × n), as rows.
    pub c: Vec<Vec<f64>>,
    /// Initial state (n values; empty: 0).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub x0: Vec<f64>,
    /// Input dead time θ (s, ≥ 0): a whole number of communication steps.
    #[serde(default)]
    pub dead_time: f64,
}

impl LtiParams {
    /// Number of states n.
    pub fn n_states(&self) -> usize {
        self.a.len()
    }

    /// Number of inputs m.
    pub fn n_inputs(&self) -> usize {
        self.b.first().map_or(0, Vec::len)
    }

    /// Number of outputs p.
    pub fn n_outputs(&self) -> usize {
        self.c.len()
    }

    /// The initial state (x0, or zeros when empty).
    pub fn initial_state(&self) -> Vec<f64> {
        if self.x0.is_empty() {
            vec![0.0; self.n_states()]
        } else {
            self.x0.clone()
        }
    }

    /// Checks sizes, finiteness, the name and the dead time; the message names what is wrong.
    pub fn check(&self) -> Result<(), ParamError> {
        let bad = |m: String| Err(ParamError(format!("lti: {m}")));
        let ok_name = !self.name.is_empty()
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !self.name.starts_with(|c: char| c.is_ascii_digit());
        if !ok_name {
            return bad(format!(
                "name {:?}: letters, digits and _, not starting with a digit",
                self.name
            ));
        }
        let (n, m, p) = (self.n_states(), self.n_inputs(), self.n_outputs());
        if n == 0 || m == 0 || p == 0 {
            return bad(format!(
                "a, b and c must each have at least one row and column (n = {n}, m = {m}, p = {p})"
            ));
        }
        for (what, rows, cols) in [("a", &self.a, n), ("b", &self.b, m), ("c", &self.c, n)] {
            let want = if what == "c" { p } else { n };
            if rows.len() != want {
                return bad(format!("{what} has {} rows, needs {want}", rows.len()));
            }
            if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
                return bad(format!(
                    "{what} row {} has {} values, needs {cols}",
                    i + 1,
                    r.len()
                ));
            }
            if rows.iter().flatten().any(|v| !v.is_finite()) {
                return bad(format!("{what} must be finite"));
            }
        }
        if !self.x0.is_empty() && self.x0.len() != n {
            return bad(format!("x0 has {} values, needs {n}", self.x0.len()));
        }
        if self.x0.iter().any(|v| !v.is_finite()) {
            return bad("x0 must be finite".into());
        }
        if !(self.dead_time.is_finite() && self.dead_time >= 0.0) {
            return bad(format!(
                "dead_time = {} s: must be finite and >= 0",
                self.dead_time
            ));
        }
        Ok(())
    }
}

/// The linear plant of [`LtiParams`] (see the module docs).
#[derive(Clone, Debug)]
pub struct Lti {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    x0: DVector<f64>,
    x: DVector<f64>,
    y: Vec<f64>,
    t: f64,
    dead_time: f64,
    /// Cached discretisation: (bits of h, Ad, Bd).
    cache: Option<(u64, DMatrix<f64>, DMatrix<f64>)>,
    /// The inputs taken and not yet applied, and the step length they were taken at.
    pub(crate) queue: Option<(f64, VecDeque<Vec<f64>>)>,
}

fn matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let cols = rows.first().map_or(0, Vec::len);
    DMatrix::from_fn(rows.len(), cols, |i, j| rows[i][j])
}

impl Lti {
    /// The plant of `p`; an error names the parameter that is wrong.
    pub fn new(p: &LtiParams) -> Result<Self, ParamError> {
        p.check()?;
        let x0 = DVector::from_vec(p.initial_state());
        let mut s = Self {
            a: matrix(&p.a),
            b: matrix(&p.b),
            c: matrix(&p.c),
            x: x0.clone(),
            x0,
            y: vec![0.0; p.n_outputs()],
            t: 0.0,
            dead_time: p.dead_time,
            cache: None,
            queue: None,
        };
        s.update_outputs();
        Ok(s)
    }

    fn update_outputs(&mut self) {
        let y = &self.c * &self.x;
        self.y.copy_from_slice(y.as_slice());
    }

    /// The dead time in steps of `h`: Ok(k), or why a step of `h` cannot be taken.
    pub fn check_step(&self, h: f64) -> Result<usize, String> {
        if self.dead_time == 0.0 || h == 0.0 {
            return Ok(0);
        }
        let steps = self.dead_time / h;
        let k = steps.round();
        if k < 1.0 || (steps - k).abs() > 1e-9 * steps {
            return Err(format!(
                "dead_time = {} s is not a whole number of communication steps (step {h} s): the \
                 plant delays its input by whole steps",
                self.dead_time
            ));
        }
        if let Some((h0, _)) = &self.queue {
            if (h - h0).abs() > 1e-9 * h0 {
                return Err(format!(
                    "dead_time = {} s needs one communication step size: {h} s after {h0} s",
                    self.dead_time
                ));
            }
        }
        Ok(k as usize)
    }

    /// Sets the state and time (a snapshot's).
    pub(crate) fn set_state(&mut self, x: &[f64], t: f64) {
        self.x.copy_from_slice(x);
        self.t = t;
        self.update_outputs();
    }
}

impl Plant for Lti {
    fn n_inputs(&self) -> usize {
        self.b.ncols()
    }
    fn n_outputs(&self) -> usize {
        self.c.nrows()
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn outputs(&self) -> &[f64] {
        &self.y
    }
    fn state(&self) -> &[f64] {
        self.x.as_slice()
    }
    /// # Panics
    /// Also when [`Lti::check_step`] refuses `h`.
    fn step(&mut self, u: &[f64], h: f64) {
        check_step_args(u, self.n_inputs(), h);
        if h == 0.0 {
            return;
        }
        let k = self.check_step(h).unwrap_or_else(|e| panic!("{e}"));
        let applied = if k == 0 {
            u.to_vec()
        } else {
            let (_, q) = self
                .queue
                .get_or_insert_with(|| (h, VecDeque::from(vec![u.to_vec(); k])));
            q.push_back(u.to_vec());
            q.pop_front().expect("the queue holds k >= 1 inputs")
        };
        let bits = h.to_bits();
        if self.cache.as_ref().map(|c| c.0) != Some(bits) {
            let (n, m) = (self.a.nrows(), self.b.ncols());
            let mut big = DMatrix::zeros(n + m, n + m);
            big.view_mut((0, 0), (n, n)).copy_from(&(&self.a * h));
            big.view_mut((0, n), (n, m)).copy_from(&(&self.b * h));
            let e = big.exp();
            let ad = e.view((0, 0), (n, n)).into_owned();
            let bd = e.view((0, n), (n, m)).into_owned();
            self.cache = Some((bits, ad, bd));
        }
        let (_, ad, bd) = self.cache.as_ref().expect("cache was just filled");
        self.x = ad * &self.x + bd * DVector::from_vec(applied);
        self.t += h;
        self.update_outputs();
    }
    fn reset(&mut self) {
        self.x = self.x0.clone();
        self.t = 0.0;
        self.queue = None;
        self.update_outputs();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first_order(dead_time: f64) -> LtiParams {
        LtiParams {
            name: "FirstOrder".into(),
            description: String::new(),
            a: vec![vec![-1.0]],
            b: vec![vec![2.0]],
            c: vec![vec![1.0]],
            x0: vec![],
            dead_time,
        }
    }

    #[test]
    fn a_step_response_is_exact_and_delayed_by_whole_steps() {
        for theta in [0.0, 0.05, 0.3] {
            let mut p = Lti::new(&first_order(theta)).unwrap();
            let h = 0.01;
            for k in 0..300 {
                let t = k as f64 * h;
                // u = 1 from t = 0.5 s (the step taken at that point).
                p.step(&[if t >= 0.5 - 1e-12 { 1.0 } else { 0.0 }], h);
                let t1 = (k + 1) as f64 * h;
                let exact = 2.0 * (1.0 - (-(t1 - 0.5 - theta).max(0.0)).exp());
                assert!((p.outputs()[0] - exact).abs() < 1e-12, "{theta} {t1}");
            }
        }
    }

    #[test]
    fn a_coupled_plant_matches_a_fine_euler_integration() {
        let p = LtiParams {
            name: "Coupled".into(),
            description: String::new(),
            a: vec![vec![-0.5, 0.3], vec![0.2, -0.8]],
            b: vec![vec![1.0, 0.4], vec![0.5, 2.0]],
            c: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            x0: vec![0.1, -0.2],
            dead_time: 0.0,
        };
        let mut lti = Lti::new(&p).unwrap();
        lti.step(&[1.0, -0.5], 1.0);
        let (mut x1, mut x2) = (0.1, -0.2);
        let n = 1_000_000;
        let dt = 1.0 / n as f64;
        for _ in 0..n {
            let d1 = -0.5 * x1 + 0.3 * x2 + 1.0 - 0.2;
            let d2 = 0.2 * x1 - 0.8 * x2 + 0.5 - 1.0;
            (x1, x2) = (x1 + dt * d1, x2 + dt * d2);
        }
        assert!((lti.outputs()[0] - x1).abs() < 1e-6 && (lti.outputs()[1] - x2).abs() < 1e-6);
    }

    #[test]
    fn a_dead_time_of_no_whole_steps_or_a_changed_step_is_refused_with_the_reason() {
        let mut p = Lti::new(&first_order(0.015)).unwrap();
        let e = p.check_step(0.01).unwrap_err();
        assert!(
            e.contains(
                "dead_time = 0.015 s is not a whole number of communication steps (step 0.01 s)"
            ),
            "{e}"
        );
        p = Lti::new(&first_order(0.02)).unwrap();
        assert_eq!(p.check_step(0.01), Ok(2));
        p.step(&[1.0], 0.01);
        let e = p.check_step(0.02).unwrap_err();
        assert!(e.contains("needs one communication step size"), "{e}");
        p.reset();
        assert_eq!(p.check_step(0.02), Ok(1));
    }

    #[test]
    fn bad_parameters_name_what_is_wrong() {
        let with = |f: fn(&mut LtiParams)| {
            let mut p = first_order(0.0);
            f(&mut p);
            Lti::new(&p).unwrap_err().0
        };
        assert!(with(|p| p.b = vec![vec![1.0], vec![2.0]]).contains("b has 2 rows, needs 1"));
        assert!(with(|p| p.c = vec![vec![1.0, 2.0]]).contains("c row 1 has 2 values, needs 1"));
        assert!(with(|p| p.a[0][0] = f64::NAN).contains("a must be finite"));
        assert!(with(|p| p.x0 = vec![1.0, 2.0]).contains("x0 has 2 values, needs 1"));
        assert!(with(|p| p.dead_time = -1.0).contains("dead_time = -1 s"));
        assert!(with(|p| p.name = "1st order".into()).contains("name"));
        assert!(with(|p| p.a = vec![]).contains("at least one row"));
    }
}
