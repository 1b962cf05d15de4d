//! `modelfree simulate --plot out.png`: per channel j, the measured output y[j] with the
//! reference y*[j] the controller tracks (`y_ref_used[j]`), and below it the control u[j]
//! (one panel with every u when the controller has not as many inputs as channels).
//!
//! Drawn in Rust (plotters' bitmap backend) with a font carried in the executable, so that it
//! needs neither Python nor a system font library.

use std::path::{Path, PathBuf};

use model_description::Named;
use modelfree_fmu::variables::Binding;
use modelfree_simulate::{Coupling, Flow, Observer, Run, Side, SimError, Trace};
use plotters::prelude::*;

/// Width of the image (px).
const WIDTH: u32 = 1200;
/// Height of a y / y* panel (px); a u panel is two thirds as high.
const PANEL: u32 = 300;

/// One line of a panel: its label and the recorded column it draws.
struct Line {
    label: String,
    column: String,
}

/// One panel: a title and its lines, sharing the time axis.
struct Panel {
    title: String,
    lines: Vec<Line>,
    /// Height (px).
    height: u32,
}

/// The plot a run will draw: where, and which recorded columns.
pub struct Plot {
    path: PathBuf,
    panels: Vec<Panel>,
}

impl Plot {
    /// The plot of the controller's channels, into `path`. The path is checked now (a PNG
    /// name, in a folder that exists) so that a bad one fails before the run, not after.
    pub fn new(path: &Path, coupling: &Coupling) -> Result<Plot, SimError> {
        let shown = path.display();
        if !path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
        {
            return Err(SimError::Usage(format!(
                "--plot {shown}: the plot is a PNG image; give a file name ending in .png"
            )));
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return Err(SimError::Io(format!(
                "{shown}: cannot write the plot: the folder {} does not exist",
                dir.display()
            )));
        }
        if path.is_dir() {
            return Err(SimError::Io(format!(
                "{shown}: cannot write the plot: it is a folder"
            )));
        }
        let md = coupling.names().of(Side::Controller);
        let has = |n: &str| md.variable(n).is_some();
        let channels = (0..).take_while(|&j| has(&Binding::Y(j).name())).count();
        let inputs = (0..).take_while(|&i| has(&Binding::U(i).name())).count();
        if channels == 0 || inputs == 0 {
            return Err(SimError::UnknownVariable(format!(
                "--plot {shown}: the controller ({}) has no y[1] or no u[1] to plot",
                md.model_name
            )));
        }
        let line = |label: String, name: String| Line {
            label,
            column: format!("controller.{name}"),
        };
        let u_panel = |title: String, range: std::ops::RangeInclusive<usize>| Panel {
            title,
            lines: range
                .map(|i| line(format!("u[{i}]"), Binding::U(i - 1).name()))
                .collect(),
            height: PANEL * 2 / 3,
        };
        let mut panels = Vec::new();
        for j in 1..=channels {
            let mut lines = vec![line(format!("y[{j}]"), Binding::Y(j - 1).name())];
            let reference = Binding::RefUsed(j - 1).name();
            if has(&reference) {
                lines.push(line(format!("y*[{j}]"), reference));
            }
            panels.push(Panel {
                title: format!("channel {j}: y[{j}] and the reference y*[{j}]"),
                lines,
                height: PANEL,
            });
            if channels == inputs {
                panels.push(u_panel(format!("channel {j}: control u[{j}]"), j..=j));
            }
        }
        if channels != inputs {
            panels.push(u_panel("controls".into(), 1..=inputs));
        }
        Ok(Plot {
            path: path.to_path_buf(),
            panels,
        })
    }

    /// The variables `run` records with the plot's appended, and how many are the run's own:
    /// the run's (or the default ones when it names none) first, so that they stay the CSV's
    /// columns, then those the plot needs and the run does not record.
    pub fn outputs(
        &self,
        coupling: &Coupling,
        run: &Run,
    ) -> Result<(Vec<String>, usize), SimError> {
        let mut names: Vec<String> = coupling
            .outputs(run)?
            .iter()
            .map(|v| v.qualified())
            .collect();
        let own = names.len();
        for l in self.panels.iter().flat_map(|p| &p.lines) {
            if !names.contains(&l.column) {
                names.push(l.column.clone());
            }
        }
        Ok((names, own))
    }

    /// Draws the recorded `trace` (which holds every column of [`Plot::outputs`]).
    pub fn draw(&self, trace: &Trace) -> Result<(), SimError> {
        let err = |e: &dyn std::fmt::Display| {
            SimError::Io(format!(
                "{}: cannot write the plot: {e}",
                self.path.display()
            ))
        };
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        )
        .map_err(|_| err(&"the built-in font is unreadable"))?;
        let height = self.panels.iter().map(|p| p.height).sum();
        let root = BitMapBackend::new(&self.path, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let t0 = trace.time.first().copied().unwrap_or(0.0);
        let t1 = trace.time.last().copied().unwrap_or(1.0);
        let t_range = if t1 > t0 { t0..t1 } else { t0..t0 + 1.0 };
        let mut rest = root;
        for (k, panel) in self.panels.iter().enumerate() {
            let (area, below) = if k + 1 < self.panels.len() {
                rest.split_vertically(panel.height)
            } else {
                (rest.clone(), rest.clone())
            };
            let columns: Vec<(&Line, Vec<f64>)> = panel
                .lines
                .iter()
                .map(|l| {
                    let c = trace
                        .column(&l.column)
                        .ok_or_else(|| err(&format!("{} was not recorded", l.column).as_str()))?;
                    Ok((l, c))
                })
                .collect::<Result<_, SimError>>()?;
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    t_range.clone(),
                    value_range(columns.iter().flat_map(|(_, c)| c)),
                )
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_labels(if panel.height < PANEL { 5 } else { 8 })
                .light_line_style(RGBColor(238, 238, 238))
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|e| err(&e))?;
            for (n, (l, c)) in columns.iter().enumerate() {
                let style = Palette99::pick(n).stroke_width(2);
                let points = trace
                    .time
                    .iter()
                    .zip(c)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(&t, &v)| (t, v));
                chart
                    .draw_series(LineSeries::new(points, style))
                    .map_err(|e| err(&e))?
                    .label(&l.label)
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(|e| err(&e))?;
            rest = below;
        }
        rest.present().map_err(|e| err(&e))
    }
}

/// The vertical range of a panel: its finite values with a margin of 5 %, or a unit range
/// around a constant (a flat line is drawn inside the panel, not on its edge).
fn value_range<'a>(values: impl Iterator<Item = &'a f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    lo - pad..hi + pad
}

/// Records every point for the plot and hands the first `shown` columns (the run's own) to
/// the CSV writer.
pub struct Recorder<'a> {
    /// The CSV writer.
    pub csv: &'a mut dyn Observer,
    /// How many of the recorded columns the CSV holds.
    pub shown: usize,
    /// Everything recorded.
    pub trace: Trace,
}

impl Observer for Recorder<'_> {
    fn start(&mut self, columns: &[String]) -> Result<(), SimError> {
        self.trace.start(columns)?;
        self.csv.start(&columns[..self.shown])
    }

    fn point(&mut self, t: f64, values: &[f64], last: bool) -> Result<Flow, SimError> {
        self.trace.point(t, values, last)?;
        self.csv.point(t, &values[..self.shown], last)
    }
}
