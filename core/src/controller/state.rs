//! The controller's dynamic state (what a sample changes), and undoing the latest sample.
//!
//! A sample overwrites the [`Head`] (O(m) values and the estimators' heads) and, while an
//! identification experiment is engaged, the experiment's state. Of the estimators' rings it
//! only takes one spare slot each, outside the windows it leaves. So restoring the head (and
//! the experiment's state when it was engaged) undoes the sample: an [`Undo`] holds no
//! samples, whatever the windows.

use super::reference::Transition;
use super::{Controller, ControllerError, Design};
use crate::estimator;
use crate::tune;
use alloc::vec;
use alloc::vec::Vec;

crate::plain_data! {
    /// The dynamic state: what a sample changes.
    pub struct State {
        /// What a sample overwrites.
        pub(super) head: Head,
        /// The identification experiment.
        pub(super) tune: tune::State,
        /// The estimators' rings: those of y, then those of u_est (as in [`Head::u_est`]).
        pub(super) rings: Vec<estimator::Ring>,
    }
}

crate::plain_data! {
    /// The part of the [`State`] that every sample overwrites.
    pub struct Head {
        /// The integral terms K_I ∫e_j.
        pub(super) integ: Vec<f64>,
        /// The latest control u_i.
        pub(super) u: Vec<f64>,
        /// What the plant received over the last interval.
        pub(super) u_last: Vec<f64>,
        /// The latest estimates F_j.
        pub(super) f: Vec<f64>,
        /// The last finite measurement of each channel.
        pub(super) last_good_y: Vec<f64>,
        /// (y_f, dy, ddy) of each channel.
        pub(super) est: Vec<[f64; 3]>,
        /// (y*, y*', y*'') of each channel used at the latest sample.
        pub(super) refs: Vec<[f64; 3]>,
        /// The reference generators' transitions.
        pub(super) transitions: Vec<Transition>,
        /// Consecutive bad samples.
        pub(super) bad_count: u32,
        /// Samples since reset.
        pub(super) samples: u64,
        /// Time of the latest sample (NaN before the first).
        pub(super) last_t: f64,
        /// The heads of the estimators of the outputs.
        pub(super) y_est: Vec<estimator::Head>,
        /// u_est[j*m + i]: the head of u_i's smoother by channel j's kernel (integral form
        /// only).
        pub(super) u_est: Vec<estimator::Head>,
        /// The runaway diagnostic.
        pub(super) watch: super::runaway::Watcher,
    }
}

crate::plain_data! {
    /// What undoing the latest sample needs: made by [`Controller::step_undoable`], used by
    /// [`Controller::undo`].
    pub struct Undo {
        /// The head from before the sample.
        head: Head,
        /// The experiment's state from before the sample, when the sample could change it.
        tune: tune::State,
        /// Whether `tune` was saved (an experiment was engaged).
        tune_saved: bool,
    }
}

impl State {
    /// The state before the first sample (the caller resets it to the configuration's).
    pub(super) fn initial(design: &Design) -> Self {
        let m = design.m;
        let estimators = design.y_est.iter().chain(&design.u_est);
        let (heads, rings): (Vec<_>, Vec<_>) = estimators
            .map(|d| {
                let s = d.initial_state();
                (s.head, s.ring)
            })
            .unzip();
        let mut heads = heads.into_iter();
        State {
            head: Head {
                integ: vec![0.0; m],
                u: vec![0.0; m],
                u_last: vec![0.0; m],
                f: vec![0.0; m],
                last_good_y: vec![0.0; m],
                est: vec![[0.0; 3]; m],
                refs: vec![[0.0; 3]; m],
                transitions: vec![Transition::at_rest(0.0); m],
                bad_count: 0,
                samples: 0,
                last_t: f64::NAN,
                y_est: heads.by_ref().take(design.y_est.len()).collect(),
                u_est: heads.collect(),
                watch: super::runaway::Watcher::new(m),
            },
            tune: design.tune.initial_state(),
            rings,
        }
    }
}

impl Controller {
    /// Whether this controller can continue from state `s`: the shape of its own, and an
    /// estimator state each of its estimators can continue from.
    pub fn check_state(&self, s: &State) -> Result<(), ControllerError> {
        let d = &self.design;
        let rings = d.y_est.iter().chain(&d.u_est);
        let ok = self.head_fits(&s.head)
            && d.tune.is_valid(&s.tune)
            && s.rings.len() == d.y_est.len() + d.u_est.len()
            && rings.zip(&s.rings).all(|(d, r)| d.is_valid_ring(r));
        if ok {
            Ok(())
        } else {
            Err(mismatch("state"))
        }
    }

    /// Continue from state `s` (restore a saved controller); refused, and nothing changed, if
    /// [`Controller::check_state`] refuses it. No allocation.
    pub fn set_state(&mut self, s: &State) -> Result<(), ControllerError> {
        self.check_state(s)?;
        self.state.clone_from(s);
        Ok(())
    }

    /// Storage for [`Controller::step_undoable`], sized for this controller (so that no sample
    /// allocates).
    pub fn new_undo(&self) -> Undo {
        Undo {
            head: self.state.head.clone(),
            tune: self.state.tune.clone(),
            tune_saved: false,
        }
    }

    /// [`Controller::step`], having saved into `undo` what undoing this sample needs. No
    /// allocation once `undo` is sized ([`Controller::new_undo`]).
    pub fn step_undoable(
        &mut self,
        s: &super::Sample,
        undo: &mut Undo,
    ) -> Result<super::StepStatus, ControllerError> {
        undo.head.clone_from(&self.state.head);
        undo.tune_saved = self.tune_engaged();
        if undo.tune_saved {
            undo.tune.clone_from(&self.state.tune);
        }
        self.step(s)
    }

    /// Undo the sample [`Controller::step_undoable`] saved `undo` for: the latest one, the
    /// tunables as they are now. Refused, and nothing changed, if `undo` does not fit this
    /// controller ([`Controller::check_undo`]). No allocation.
    pub fn undo(&mut self, undo: &Undo) -> Result<(), ControllerError> {
        self.check_undo(undo)?;
        self.state.head.clone_from(&undo.head);
        if undo.tune_saved {
            self.state.tune.clone_from(&undo.tune);
        }
        Ok(())
    }

    /// Undo the latest sample and take it again with `s` (the FMU's redo of a sample when
    /// inputs or tunables change at the same instant); `undo` stays the record of that
    /// instant, for another redo, and saves nothing it already holds. Refused, and nothing
    /// changed, if `undo` does not fit. No allocation.
    pub fn redo(
        &mut self,
        s: &super::Sample,
        undo: &mut Undo,
    ) -> Result<super::StepStatus, ControllerError> {
        self.undo(undo)?;
        // The tunables may have engaged an experiment since the record was made.
        if !undo.tune_saved && self.tune_engaged() {
            undo.tune.clone_from(&self.state.tune);
            undo.tune_saved = true;
        }
        self.step(s)
    }

    /// Whether `undo` has the shape of this controller's (it may come from a saved FMU state).
    pub fn check_undo(&self, undo: &Undo) -> Result<(), ControllerError> {
        if self.head_fits(&undo.head) && (!undo.tune_saved || self.design.tune.is_valid(&undo.tune))
        {
            Ok(())
        } else {
            Err(mismatch("undo record"))
        }
    }

    fn head_fits(&self, h: &Head) -> bool {
        let d = &self.design;
        let m = d.m;
        let shape = [
            h.integ.len(),
            h.u.len(),
            h.u_last.len(),
            h.f.len(),
            h.last_good_y.len(),
            h.est.len(),
            h.refs.len(),
            h.transitions.len(),
        ]
        .iter()
        .all(|&n| n == m);
        let heads = |designs: &[estimator::Design], heads: &[estimator::Head]| {
            designs.len() == heads.len()
                && designs.iter().zip(heads).all(|(d, h)| d.is_valid_head(h))
        };
        shape && h.watch.fits(m) && heads(&d.y_est, &h.y_est) && heads(&d.u_est, &h.u_est)
    }
}

fn mismatch(what: &str) -> ControllerError {
    ControllerError::Parameter(alloc::format!(
        "{what} does not match this controller's configuration"
    ))
}
