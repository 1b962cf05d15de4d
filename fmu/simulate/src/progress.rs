//! How far a run has come, told now and then to a progress display (a terminal's progress bar)
//! at a cost the master's loop does not notice: the clock is read once every [`Pace::CHECK`]
//! points, and a report is made at most once per period.

use std::time::{Duration, Instant};

use crate::error::SimError;
use crate::master::{Flow, Observer};

/// When to report again: [`Pace::due`] is called once per point.
#[derive(Clone, Debug)]
pub struct Pace {
    every: Duration,
    last: Instant,
    count: u32,
}

impl Pace {
    /// Points between two readings of the clock (a reading costs tens of ns, a point at least
    /// a few hundred: the loop does not notice it).
    pub const CHECK: u32 = 256;

    /// Due at most once per `every`, the first time `every` after now.
    pub fn new(every: Duration) -> Pace {
        Pace {
            every,
            last: Instant::now(),
            count: 0,
        }
    }

    /// True when a report is due: on every [`Pace::CHECK`]-th call at which `every` has
    /// passed since the last report.
    #[inline]
    pub fn due(&mut self) -> bool {
        self.count += 1;
        if self.count < Self::CHECK {
            return false;
        }
        self.count = 0;
        let now = Instant::now();
        if now.duration_since(self.last) < self.every {
            return false;
        }
        self.last = now;
        true
    }
}

/// The period of the reports a [`Reporting`] observer makes: a bar redrawn ten times a second
/// moves smoothly.
pub const REPORT_EVERY: Duration = Duration::from_millis(100);

/// An observer that hands every point on to `inner` and, every [`REPORT_EVERY`] or so, tells
/// `report` the part of the run done: (t − start) / (stop − start), in [0, 1].
pub struct Reporting<'a> {
    inner: &'a mut dyn Observer,
    report: &'a mut dyn FnMut(f64),
    start: f64,
    span: f64,
    pace: Pace,
}

impl<'a> Reporting<'a> {
    /// Reports on a run from `start` to `stop` (s).
    pub fn new(
        inner: &'a mut dyn Observer,
        start: f64,
        stop: f64,
        report: &'a mut dyn FnMut(f64),
    ) -> Reporting<'a> {
        Reporting {
            inner,
            report,
            start,
            span: stop - start,
            pace: Pace::new(REPORT_EVERY),
        }
    }
}

impl Observer for Reporting<'_> {
    fn start(&mut self, columns: &[String]) -> Result<(), SimError> {
        self.inner.start(columns)
    }

    fn point(&mut self, t: f64, values: &[f64], last: bool) -> Result<Flow, SimError> {
        let flow = self.inner.point(t, values, last)?;
        if self.pace.due() {
            let done = if self.span > 0.0 {
                ((t - self.start) / self.span).clamp(0.0, 1.0)
            } else {
                1.0
            };
            (self.report)(done);
        }
        Ok(flow)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::Trace;

    #[test]
    fn the_clock_is_read_once_every_check_points_and_reports_wait_their_period() {
        let mut p = Pace::new(Duration::ZERO);
        let due: Vec<u32> = (1..=3 * Pace::CHECK).filter(|_| p.due()).collect();
        assert_eq!(due.len(), 3);
        let mut slow = Pace::new(Duration::from_secs(3600));
        assert!((0..10 * Pace::CHECK).all(|_| !slow.due()));
    }

    #[test]
    fn reports_the_part_done_and_passes_every_point_on() {
        let mut trace = Trace::default();
        let mut seen = Vec::new();
        let mut report = |f: f64| seen.push(f);
        let mut r = Reporting::new(&mut trace, 1.0, 3.0, &mut report);
        r.pace = Pace::new(Duration::ZERO);
        r.start(&["x".to_string()]).unwrap();
        let n = 4 * Pace::CHECK as usize;
        for k in 0..=n {
            let t = 1.0 + 2.0 * k as f64 / n as f64;
            assert_eq!(r.point(t, &[t], k == n).unwrap(), Flow::Continue);
        }
        assert_eq!(trace.len(), n + 1);
        // Due at the CHECK-th point, the 2 CHECK-th, ...: t_k with k = i CHECK - 1.
        let want: Vec<f64> = (1..=4)
            .map(|i| (i * Pace::CHECK as usize - 1) as f64 / n as f64)
            .collect();
        assert_eq!(seen, want);
    }
}
