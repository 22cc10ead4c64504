//! The simulation log: named columns of samples, written as CSV with a JSON sidecar.
//!
//! Numbers are written in their shortest round-trip form (Ryū: `0.0001`, `1.2345e-7`, `NaN`), so
//! reading the CSV back gives the identical bits, and the same simulation gives the same bytes.

use serde_json::Value;
use std::io::{self, Write};

/// A table of equally long, named columns, and a JSON description of how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    /// Sidecar: preset name and every parameter, seed, excitation, version.
    pub metadata: Value,
}

impl Log {
    /// An empty log with the given column names, each with room for `capacity` rows.
    pub fn new(names: &[&str], capacity: usize) -> Log {
        Log {
            names: names.iter().map(|s| s.to_string()).collect(),
            columns: names.iter().map(|_| Vec::with_capacity(capacity)).collect(),
            metadata: Value::Null,
        }
    }

    /// A log of the given columns (all of one length), in the order of `names`.
    pub fn from_columns(names: &[&str], columns: Vec<Vec<f64>>) -> Log {
        debug_assert_eq!(names.len(), columns.len());
        debug_assert!(columns.iter().all(|c| c.len() == columns[0].len()));
        Log { names: names.iter().map(|s| s.to_string()).collect(), columns, metadata: Value::Null }
    }

    /// Appends one row (one value per column, in column order).
    #[inline]
    pub fn push_row(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.columns.len());
        for (c, v) in self.columns.iter_mut().zip(row) {
            c.push(*v);
        }
    }

    /// Column names in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Whether the log has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|i| self.columns[i].as_slice())
    }

    /// Writes the CSV: a header line of names, then one line per row.
    pub fn to_csv(&self, out: &mut impl Write) -> io::Result<()> {
        let names: Vec<&str> = self.names.iter().map(String::as_str).collect();
        let mut csv = CsvRows::new(io::BufWriter::new(out), &names)?;
        for r in 0..self.len() {
            csv.write_row(self.columns.iter().map(|c| c[r]))?;
        }
        csv.into_inner().flush()
    }

    /// The sidecar as pretty JSON text.
    pub fn metadata_json(&self) -> String {
        sidecar_json(&self.metadata)
    }
}

/// A sidecar (a [`Log`]'s metadata, or what [`simulate_to`](crate::simulate_to) returns) as
/// pretty JSON text.
pub fn sidecar_json(metadata: &Value) -> String {
    serde_json::to_string_pretty(metadata).unwrap_or_else(|_| "null".into())
}

/// A CSV written row by row as a run makes it: the same bytes as [`Log::to_csv`], without
/// holding the log (a [`RowSink`](crate::RowSink) for [`simulate_to`](crate::simulate_to)).
#[derive(Debug)]
pub struct CsvRows<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> CsvRows<W> {
    /// Starts the CSV with its header line of `names` (give `out` a buffer: rows are written
    /// one line at a time).
    pub fn new(mut out: W, names: &[&str]) -> io::Result<CsvRows<W>> {
        writeln!(out, "{}", names.join(","))?;
        Ok(CsvRows { out, line: String::with_capacity(24 * names.len()) })
    }

    /// Writes one row.
    pub fn write_row(&mut self, values: impl IntoIterator<Item = f64>) -> io::Result<()> {
        self.line.clear();
        let mut number = ryu::Buffer::new();
        for (i, v) in values.into_iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            // The shortest string that parses back to the same value (Ryū: about four times
            // faster than `Display`, which also never uses an exponent: 1e-300 is 300 digits).
            self.line.push_str(number.format(v));
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// The writer, after the last row (not flushed).
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> crate::RowSink for CsvRows<W> {
    fn write_rows(&mut self, _first: usize, columns: &[&[f64]]) -> io::Result<()> {
        for r in 0..columns.first().map_or(0, |c| c.len()) {
            self.write_row(columns.iter().map(|c| c[r]))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips_exactly() {
        let mut log = Log::new(&["t", "y"], 3);
        let vals = [0.1 + 0.2, 1e-300, -123456.789e-17, f64::MIN_POSITIVE, 1.0 / 3.0];
        for v in vals {
            log.push_row(&[v, -v]);
        }
        let mut buf = Vec::new();
        log.to_csv(&mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,y"));
        for (line, v) in lines.zip(vals) {
            let mut f = line.split(',').map(|s| s.parse::<f64>().unwrap());
            assert_eq!(f.next().unwrap().to_bits(), v.to_bits());
            assert_eq!(f.next().unwrap().to_bits(), (-v).to_bits());
        }
    }
}
