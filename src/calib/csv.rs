//! Reading nine-point calibration pairs from CSV (`u_px,v_px,x_mm,y_mm`, one pair a row).

use std::path::Path;

use super::error::CalibError;
use super::nine_point::PointPair;

/// The header row a pairs CSV must start with.
pub const PAIRS_CSV_HEADER: &str = "u_px,v_px,x_mm,y_mm";

const COLUMNS: [&str; 4] = ["u_px", "v_px", "x_mm", "y_mm"];

/// The largest magnitude a cell may have (pixels or millimetres): beyond it a fit overflows.
const MAX_CELL: f64 = 1e9;

/// Read calibration pairs from a CSV file with the header [`PAIRS_CSV_HEADER`]; blank lines and
/// lines starting with `#` are skipped, cells may be padded with spaces. Errors name the file, the
/// 1-based line and, for a bad cell, the column.
pub fn read_pairs_csv(path: &Path) -> Result<Vec<PointPair>, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|error| CalibError::Io { path: path.to_owned(), error })?;
    parse_pairs_csv(&text, path)
}

/// Parse the text of a pairs CSV; `path` is only used in error messages.
pub fn parse_pairs_csv(text: &str, path: &Path) -> Result<Vec<PointPair>, CalibError> {
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_start_matches('\u{feff}').trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let header_ok = |l: &str| l.split(',').map(str::trim).eq(COLUMNS);
    match rows.next() {
        Some((_, l)) if header_ok(l) => {}
        found => {
            let (line, found) = found.map_or((1, String::new()), |(n, l)| (n, l.to_owned()));
            return Err(CalibError::CsvHeader { path: path.to_owned(), line, found, expected: PAIRS_CSV_HEADER });
        }
    }
    rows.map(|(line, l)| {
        let cells: Vec<&str> = l.split(',').map(str::trim).collect();
        if cells.len() != COLUMNS.len() {
            return Err(CalibError::CsvRowLength { path: path.to_owned(), line, found: cells.len(), expected: COLUMNS.len() });
        }
        let mut v = [0.0; 4];
        for (k, (cell, column)) in cells.iter().zip(COLUMNS).enumerate() {
            v[k] = cell
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && x.abs() <= MAX_CELL)
                .ok_or_else(|| CalibError::CsvCell { path: path.to_owned(), line, column, value: (*cell).to_owned() })?;
        }
        Ok(PointPair { u_px: v[0], v_px: v[1], x_mm: v[2], y_mm: v[3] })
    })
    .collect()
}
