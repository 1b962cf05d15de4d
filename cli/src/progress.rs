//! The progress bar of long work on a terminal (`indicatif`): shown on standard error once a
//! piece of work has lasted [`SHOW_AFTER`] (or `MODELFREE_PROGRESS_AFTER` seconds), with the
//! part done and the time left; never when standard error is not a terminal (a pipe, a file,
//! CI) or with `--quiet`.

use std::cell::{Cell, RefCell};
use std::io::IsTerminal as _;
use std::time::{Duration, Instant};

use indicatif::{HumanDuration, ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// Work that ends sooner shows no bar: a bar that flashes by is noise.
pub const SHOW_AFTER: Duration = Duration::from_secs(1);

/// [`SHOW_AFTER`], or the environment's `MODELFREE_PROGRESS_AFTER` (s, ≥ 0) where it is a
/// number: 0 shows the bar from the first report (the tests, whatever the machine's speed).
fn show_after() -> Duration {
    std::env::var("MODELFREE_PROGRESS_AFTER")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .and_then(|s| Duration::try_from_secs_f64(s).ok())
        .unwrap_or(SHOW_AFTER)
}

/// Positions of the bar: the part done in steps of 1/RESOLUTION.
const RESOLUTION: u64 = 10_000;

/// The bar's position of a part done.
fn position(done: f64) -> u64 {
    (done * RESOLUTION as f64) as u64
}

/// The time the rest of the work takes at the pace of the last `since` seconds, in which the
/// part done went from `from` to `done`; none before it has moved.
fn time_left(since: Duration, from: f64, done: f64) -> Option<Duration> {
    let secs = since.as_secs_f64() * (1.0 - done) / (done - from);
    // try_: no panic on whatever a ratio of tiny differences gives.
    (done > from)
        .then(|| Duration::try_from_secs_f64(secs).ok())
        .flatten()
}

/// A progress bar for one piece of work at a time ([`Bar::stage`]), drawn only when wanted.
/// Shared by reference: its reports come from inside the master's observers.
pub struct Bar {
    enabled: bool,
    /// How long a piece of work lasts before its bar appears.
    after: Duration,
    label: RefCell<String>,
    start: Cell<Instant>,
    bar: RefCell<Option<ProgressBar>>,
}

impl Bar {
    /// A bar for work called `label`, drawn if standard error is a terminal and not `quiet`.
    pub fn new(label: &str, quiet: bool) -> Bar {
        Bar::with(label, !quiet && std::io::stderr().is_terminal())
    }

    /// A bar that is drawn (`enabled`) or not, whatever standard error is.
    pub fn with(label: &str, enabled: bool) -> Bar {
        Bar {
            enabled,
            after: show_after(),
            label: RefCell::new(label.to_string()),
            start: Cell::new(Instant::now()),
            bar: RefCell::new(None),
        }
    }

    /// The next piece of work: the bar is cleared and its clock restarted.
    pub fn stage(&self, label: &str) {
        self.clear();
        *self.label.borrow_mut() = label.to_string();
        self.start.set(Instant::now());
    }

    /// The part done, in [0, 1]; the bar appears once the work has lasted `after`.
    pub fn set(&self, done: f64) {
        if !self.enabled {
            return;
        }
        let done = done.clamp(0.0, 1.0);
        let mut slot = self.bar.borrow_mut();
        let now = Instant::now();
        match slot.as_ref() {
            Some(b) => b.set_position(position(done)),
            None if now.duration_since(self.start.get()) < self.after => {}
            None => *slot = Some(self.draw((now, done))),
        }
    }

    /// The bar, from the first report on (`first`: when, and the part done then).
    fn draw(&self, first: (Instant, f64)) -> ProgressBar {
        // The time left at the pace since the first report: what came before it (loading,
        // instantiating) is not work the rest of the run repeats.
        let left = move |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = match time_left(first.0.elapsed(), first.1, s.fraction() as f64) {
                Some(t) => write!(w, "{}", HumanDuration(t)),
                None => write!(w, "?"),
            };
        };
        let style = ProgressStyle::with_template("{msg} [{wide_bar}] {percent:>3}%, {left} left")
            .expect("a valid template")
            .with_key("left", left)
            .progress_chars("=> ");
        let bar = ProgressBar::with_draw_target(Some(RESOLUTION), ProgressDrawTarget::stderr())
            .with_style(style)
            .with_message(self.label.borrow().clone())
            .with_position(position(first.1));
        bar.tick();
        bar
    }

    /// Runs `f` with the bar taken off the screen (for lines printed while it shows).
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match self.bar.borrow().as_ref() {
            Some(b) => b.suspend(f),
            None => f(),
        }
    }

    /// Takes the bar off the screen (until the next [`Bar::set`] of a later stage).
    pub fn clear(&self) {
        if let Some(b) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Bar {
        fn shown(&self) -> bool {
            self.bar.borrow().is_some()
        }
    }

    #[test]
    fn the_time_left_is_at_the_pace_since_the_first_report() {
        let s = Duration::from_secs;
        // From 20 % to 50 % in 3 s: the other half takes 5 s.
        assert_eq!(time_left(s(3), 0.2, 0.5), Some(s(5)));
        assert_eq!(time_left(s(3), 0.2, 1.0), Some(s(0)));
        assert_eq!(time_left(s(3), 0.2, 0.2), None);
    }

    #[test]
    fn a_bar_shows_only_after_a_second_and_only_when_enabled() {
        let mut on = Bar::with("work", true);
        on.after = SHOW_AFTER;
        on.set(0.5);
        assert!(!on.shown(), "shown before SHOW_AFTER");
        on.start.set(Instant::now() - SHOW_AFTER);
        on.set(0.5);
        assert!(on.shown());
        on.set(0.75);
        let position = on.bar.borrow().as_ref().map(ProgressBar::position);
        assert_eq!(position, Some(3 * RESOLUTION / 4));
        on.stage("next");
        assert!(!on.shown(), "a new stage starts without a bar");
        let mut off = Bar::with("work", false);
        off.after = SHOW_AFTER;
        off.start.set(Instant::now() - 10 * SHOW_AFTER);
        off.set(0.5);
        assert!(!off.shown());
        assert_eq!(off.suspend(|| 7), 7);
    }
}
