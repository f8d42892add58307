//! The run folder's per-tick CSV files (`truth.csv`, `estimates.csv`, written by the sim's
//! `record.rs`) read back as columns of numbers, looked up by their header names.

use anyhow::{Context, Result, bail};
use std::collections::HashMap;
use std::path::Path;

/// A CSV file of numbers: every column by name, one value per row.
#[derive(Debug, Default)]
pub struct Table {
    index: HashMap<String, usize>,
    columns: Vec<Vec<f64>>,
}

impl Table {
    /// Reads `path`; every cell must be a number (the sim writes nothing else).
    pub fn load(path: &Path) -> Result<Table> {
        let file =
            std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
        Table::from_reader(file).with_context(|| format!("parsing {}", path.display()))
    }

    /// Parses CSV text with a header line.
    #[cfg(test)]
    pub fn parse(text: &str) -> Result<Table> {
        Table::from_reader(text.as_bytes())
    }

    /// Reads CSV with a header line from `r`; a cell that is not a number is an error.
    pub fn from_reader(r: impl std::io::Read) -> Result<Table> {
        let mut csv = csv::ReaderBuilder::new().has_headers(true).from_reader(r);
        let names: Vec<String> = csv
            .headers()
            .context("no header line")?
            .iter()
            .map(str::to_owned)
            .collect();
        let index: HashMap<String, usize> = names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), i))
            .collect();
        if index.len() != names.len() {
            bail!("duplicate column names in {names:?}");
        }
        let mut columns = vec![Vec::new(); names.len()];
        for (row, record) in csv.records().enumerate() {
            // Rows are numbered as in the file: the header is line 1.
            let record = record.with_context(|| format!("row {}", row + 2))?;
            for (col, cell) in columns.iter_mut().zip(record.iter()) {
                let v: f64 = cell
                    .parse()
                    .with_context(|| format!("row {}: {cell:?} is not a number", row + 2))?;
                col.push(v);
            }
        }
        Ok(Table { index, columns })
    }

    /// Number of rows.
    #[cfg(test)]
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// The column `name`.
    pub fn col(&self, name: &str) -> Result<&[f64]> {
        let i = self
            .index
            .get(name)
            .with_context(|| format!("no column {name:?}"))?;
        Ok(&self.columns[*i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_found_by_name_and_bad_rows_are_refused() {
        let t = Table::parse("tick,x_m\n0,1.5\n1,-2\n").expect("parse");
        assert_eq!(t.rows(), 2);
        assert_eq!(t.col("x_m").expect("x"), &[1.5, -2.0]);
        assert!(t.col("y_m").is_err());
        assert!(Table::parse("a,b\n1\n").is_err(), "short row");
        assert!(Table::parse("a,b\n1,x\n").is_err(), "not a number");
        assert!(Table::parse("a,a\n1,2\n").is_err(), "duplicate name");
    }
}
