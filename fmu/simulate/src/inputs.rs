//! Inputs given as a table (fmusim's `--input-file`): a time column, then one column per
//! input variable; applied piecewise-constant.

use std::path::Path;

use crate::error::SimError;

/// A table of input values over time. At a time t the inputs take the values of the last row
/// whose time is at most t (the first row's before it): piecewise constant, continuous from
/// the right, as a setpoint schedule is.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct InputTable {
    /// Where the table came from (a file name), for messages.
    pub source: String,
    /// The times of the rows (s), non-decreasing.
    pub time: Vec<f64>,
    /// One column per variable: its name as written (`controller.setpoint[1]` or a bare name)
    /// and its value at each row.
    pub columns: Vec<(String, Vec<f64>)>,
}

impl InputTable {
    /// A table from columns; refuses a column whose length differs from the time column's, a
    /// time that is not finite or goes backwards, and an empty table.
    pub fn new(
        source: impl Into<String>,
        time: Vec<f64>,
        columns: Vec<(String, Vec<f64>)>,
    ) -> Result<InputTable, SimError> {
        let source = source.into();
        let bad = |m: String| SimError::InputFile(format!("{source}: {m}"));
        if time.is_empty() {
            return Err(bad("no rows".into()));
        }
        if let Some(i) = time.iter().position(|t| !t.is_finite()) {
            return Err(bad(format!(
                "row {}: time {} is not finite",
                i + 1,
                time[i]
            )));
        }
        if let Some(i) = time.windows(2).position(|w| w[1] < w[0]) {
            return Err(bad(format!(
                "row {}: time {} comes before the previous row's {}",
                i + 2,
                time[i + 1],
                time[i]
            )));
        }
        for (name, v) in &columns {
            if v.len() != time.len() {
                return Err(bad(format!(
                    "column {name} has {} values for {} times",
                    v.len(),
                    time.len()
                )));
            }
        }
        Ok(InputTable {
            source,
            time,
            columns,
        })
    }

    /// Reads a CSV file: a header whose first column is `time` (or `t`), then one column per
    /// variable, one row per time; every cell a number.
    pub fn read_csv(path: &Path) -> Result<InputTable, SimError> {
        let source = path.display().to_string();
        let bad = |m: String| SimError::InputFile(format!("{source}: {m}"));
        let mut r = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| SimError::Io(format!("{source}: {e}")))?;
        let header: Vec<String> = r
            .headers()
            .map_err(|e| bad(e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        match header.first().map(String::as_str) {
            Some("time") | Some("t") => {}
            Some(other) => {
                return Err(bad(format!(
                    "the first column must be the time, named `time`, not `{other}`"
                )))
            }
            None => return Err(bad("no header".into())),
        }
        let mut time = Vec::new();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len() - 1];
        for (row, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| bad(e.to_string()))?;
            for (c, cell) in rec.iter().enumerate() {
                let x: f64 = cell.parse().map_err(|_| {
                    bad(format!(
                        "row {}, column {}: `{cell}` is not a number",
                        row + 1,
                        header[c]
                    ))
                })?;
                if c == 0 {
                    time.push(x);
                } else {
                    cols[c - 1].push(x);
                }
            }
        }
        let columns = header.into_iter().skip(1).zip(cols).collect();
        InputTable::new(source, time, columns)
    }

    /// The row in force at `t`, moving `cursor` (the row of the previous call) forward; times
    /// must be asked for in non-decreasing order.
    #[inline]
    pub fn row_at(&self, t: f64, cursor: &mut usize) -> usize {
        while *cursor + 1 < self.time.len() && self.time[*cursor + 1] <= t {
            *cursor += 1;
        }
        *cursor
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_hold_until_the_next_time() {
        let t = InputTable::new(
            "x",
            vec![0.0, 1.0, 4.0],
            vec![("a".into(), vec![0.0, 1.0, 2.0])],
        )
        .unwrap();
        let mut c = 0;
        let rows: Vec<usize> = [-1.0, 0.0, 0.99, 1.0, 3.0, 4.0, 9.0]
            .iter()
            .map(|&x| t.row_at(x, &mut c))
            .collect();
        assert_eq!(rows, [0, 0, 0, 1, 1, 2, 2]);
    }

    #[test]
    fn bad_tables_are_named() {
        let e = InputTable::new("f.csv", vec![0.0, 2.0, 1.0], vec![]).unwrap_err();
        assert!(e.to_string().starts_with("f.csv: row 3: time 1"), "{e}");
        let e = InputTable::new("f.csv", vec![0.0], vec![("a".into(), vec![])]).unwrap_err();
        assert!(e.to_string().contains("column a has 0 values"), "{e}");
        let d = std::env::temp_dir().join(format!("sim-inputs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join("ref.csv");
        std::fs::write(&f, "time,setpoint[1]\n0,1\n1,x\n").unwrap();
        let e = InputTable::read_csv(&f).unwrap_err().to_string();
        assert!(
            e.ends_with("row 2, column setpoint[1]: `x` is not a number"),
            "{e}"
        );
        std::fs::write(&f, "when,setpoint[1]\n0,1\n").unwrap();
        let e = InputTable::read_csv(&f).unwrap_err().to_string();
        assert!(e.contains("named `time`, not `when`"), "{e}");
        std::fs::write(&f, "time,\"alpha[1,1]\"\n0, 1\n2, 3\n").unwrap();
        let t = InputTable::read_csv(&f).unwrap();
        assert_eq!(t.columns, vec![("alpha[1,1]".to_string(), vec![1.0, 3.0])]);
        assert_eq!(t.time, vec![0.0, 2.0]);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
