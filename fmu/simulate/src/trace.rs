//! What a run records: a [`Trace`] in memory, or a CSV file written point by point.

use std::fs::File;
use std::io::Write;
use std::path::Path;

use crate::error::SimError;
use crate::master::{Flow, Observer};

/// The recorded variables of a run, point by point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Qualified names of the recorded variables (`controller.u[1]`, `plant.y[1]`).
    pub columns: Vec<String>,
    /// Time of each point (s).
    pub time: Vec<f64>,
    /// The values, row-major: point k, column j is `values[k * columns.len() + j]`.
    pub values: Vec<f64>,
}

impl Trace {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// True if no point was recorded.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Index of a column by qualified name.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of one column (by qualified name), point by point.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.column_index(name)?;
        let w = self.columns.len();
        Some(self.values.iter().skip(j).step_by(w).copied().collect())
    }

    /// The values recorded at point `k`.
    pub fn row(&self, k: usize) -> &[f64] {
        let w = self.columns.len();
        &self.values[k * w..(k + 1) * w]
    }

    /// Writes the trace as [`CsvWriter`] does.
    pub fn write_csv(&self, path: &Path) -> Result<(), SimError> {
        let mut w = CsvWriter::create(path)?;
        w.start(&self.columns)?;
        for k in 0..self.len() {
            w.point(self.time[k], self.row(k), k + 1 == self.len())?;
        }
        w.finish()
    }
}

impl Observer for Trace {
    fn start(&mut self, columns: &[String]) -> Result<(), SimError> {
        self.columns = columns.to_vec();
        Ok(())
    }

    fn point(&mut self, t: f64, values: &[f64], _last: bool) -> Result<Flow, SimError> {
        self.time.push(t);
        self.values.extend_from_slice(values);
        Ok(Flow::Continue)
    }
}

/// Writes the points to a CSV file as they come: a header `time,<qualified names>`, then one
/// row per point, every number in its shortest form that reads back bit for bit. Flushed at
/// every point's end of line by [`CsvWriter::finish`] and on drop, so that a run that fails
/// leaves the file ending at its last good point.
pub struct CsvWriter {
    /// The file's name, or "standard output", for messages.
    name: String,
    out: csv::Writer<Box<dyn Write>>,
    row: Vec<f64>,
}

impl CsvWriter {
    /// Creates (truncates) the file.
    pub fn create(path: &Path) -> Result<CsvWriter, SimError> {
        let file =
            File::create(path).map_err(|e| SimError::Io(format!("{}: {e}", path.display())))?;
        Ok(CsvWriter::to(path.display().to_string(), Box::new(file)))
    }

    /// Writes to standard output.
    pub fn stdout() -> CsvWriter {
        CsvWriter::to("standard output".into(), Box::new(std::io::stdout()))
    }

    fn to(name: String, w: Box<dyn Write>) -> CsvWriter {
        CsvWriter {
            name,
            out: csv::Writer::from_writer(w),
            row: Vec::new(),
        }
    }

    fn io(&self, e: impl std::fmt::Display) -> SimError {
        SimError::Io(format!("{}: {e}", self.name))
    }

    /// Flushes what was written.
    pub fn finish(&mut self) -> Result<(), SimError> {
        // Flushes the csv buffer and the file's.
        self.out.flush().map_err(|e| self.io(e))
    }
}

impl Observer for CsvWriter {
    fn start(&mut self, columns: &[String]) -> Result<(), SimError> {
        let mut head = vec!["time"];
        head.extend(columns.iter().map(String::as_str));
        self.out.write_record(&head).map_err(|e| self.io(e))
    }

    fn point(&mut self, t: f64, values: &[f64], _last: bool) -> Result<Flow, SimError> {
        self.row.clear();
        self.row.push(t);
        self.row.extend_from_slice(values);
        // serde writes floats with ryu: shortest round-trip digits.
        self.out.serialize(&self.row).map_err(|e| self.io(e))?;
        Ok(Flow::Continue)
    }
}

impl Drop for CsvWriter {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
