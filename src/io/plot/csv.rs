//! The numeric CSV reader: a header line of column names, then rows of numbers, read
//! column-wise (a run's diagnostics.csv, for its plots).

use std::path::Path;

use crate::io::atomic::IoError;

/// A numeric CSV table read column-wise (see [`read_csv`]).
#[derive(Debug, Clone, Default)]
pub struct CsvTable {
    /// Column names from the header line, trimmed.
    pub columns: Vec<String>,
    /// `data[j][i]` is row `i` of column `j`; cells that are empty, missing or not a
    /// number are NaN.
    pub data: Vec<Vec<f64>>,
}

impl CsvTable {
    /// The values of the column called `name`, if there is one.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|j| self.data[j].as_slice())
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.data.first().map_or(0, Vec::len)
    }
}

/// Reads a comma-separated file whose first non-empty, non-`#` line names the columns
/// and whose other lines hold numbers. Blank lines and `#` comment lines are skipped;
/// short rows are padded with NaN, extra cells ignored.
///
/// Errors: [`IoError::Io`] if the file cannot be read, [`IoError::Parse`] if it has no
/// header line.
pub fn read_csv(path: &Path) -> Result<CsvTable, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'));
    let header = lines
        .next()
        .ok_or_else(|| IoError::parse(path, "no header line"))?;
    let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let mut data = vec![Vec::new(); columns.len()];
    for line in lines {
        let mut cells = line.split(',');
        for col in data.iter_mut() {
            let v = cells
                .next()
                .and_then(|c| c.trim().parse::<f64>().ok())
                .unwrap_or(f64::NAN);
            col.push(v);
        }
    }
    Ok(CsvTable { columns, data })
}
