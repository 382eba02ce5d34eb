//! The one error type of the `calib` stage.

use std::path::PathBuf;

/// Everything that can go wrong while calibrating: bad or degenerate measurements, and bad files.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// Fewer measurements than the model has to have.
    #[error("{what}: need at least {needed}, got {got}")]
    TooFew {
        /// What was counted (pairs, images, stations, target points).
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// How many were given.
        got: usize,
    },
    /// Two inputs that must pair up one to one have different lengths.
    #[error("{what}: {left} against {right} values; they must pair up one to one")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// Length of the first.
        left: usize,
        /// Length of the second.
        right: usize,
    },
    /// A value that must be finite (and positive where `positive` says so) is not.
    #[error("{what} #{index} is {value}; expected a finite{} number", if *.positive { ", positive" } else { "" })]
    BadValue {
        /// Which quantity.
        what: &'static str,
        /// Index of the offending entry (0-based).
        index: usize,
        /// The value found.
        value: f64,
        /// Whether the value must also be positive.
        positive: bool,
    },
    /// The points do not span the plane (collinear or coincident): the map is not determined.
    #[error(
        "{what} are collinear or coincident: their spread across the line is {ratio:.2e} of the \
         spread along it (at least {min_ratio:.0e} needed)"
    )]
    Degenerate {
        /// Which points or motions.
        what: &'static str,
        /// Smallest over largest singular value of the centred data.
        ratio: f64,
        /// The threshold that was not reached.
        min_ratio: f64,
    },
    /// The robot motions do not determine the hand-eye rotation (all about one axis, or too small).
    #[error(
        "hand-eye: the relative robot motions rotate about one axis only (second/first spread \
         {ratio:.2e}, at least {min_ratio:.0e} needed): add stations tilted about another axis"
    )]
    DegenerateMotions {
        /// Second over first singular value of the rotation-axis correlation.
        ratio: f64,
        /// The threshold that was not reached.
        min_ratio: f64,
    },
    /// A target point lies on or behind the camera plane, so it cannot be projected.
    #[error("station {station}: target point {point} is not in front of the camera (depth {depth_m:.4} m)")]
    BehindCamera {
        /// Station (image) index.
        station: usize,
        /// Target point index.
        point: usize,
        /// Its depth along the optical axis.
        depth_m: f64,
    },
    /// A problem with one hand-eye station's data.
    #[error("hand-eye station {station}: {problem}")]
    AtStation {
        /// Station index (0-based).
        station: usize,
        /// What is wrong with it.
        problem: Box<CalibError>,
    },
    /// Zhang's closed form or the stereo pairing found no camera: the views do not determine it.
    #[error("camera calibration: {problem}")]
    NotDetermined {
        /// Why (which views, which quantity).
        problem: String,
    },
    /// A file could not be read. (The cause is part of the message, not a `source()`, so that an
    /// error chain does not print it twice.)
    #[error("{}: cannot read: {error}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A CSV file's header row is not the expected one.
    #[error("{}:{line}: header is `{found}`; expected `{expected}`", .path.display())]
    CsvHeader {
        /// The file.
        path: PathBuf,
        /// 1-based line of the header.
        line: usize,
        /// The header found.
        found: String,
        /// The header expected.
        expected: &'static str,
    },
    /// A CSV row has the wrong number of cells.
    #[error("{}:{line}: {found} cells; expected {expected}", .path.display())]
    CsvRowLength {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Cells found.
        found: usize,
        /// Cells expected.
        expected: usize,
    },
    /// A CSV cell is not a finite number of at most 1e9 in magnitude.
    #[error("{}:{line}: column `{column}` is `{value}`; expected a finite number (at most 1e9 in magnitude)", .path.display())]
    CsvCell {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The column's header name.
        column: &'static str,
        /// The cell's text.
        value: String,
    },
    /// A file whose data is unusable as a whole (too few pairs, collinear points).
    #[error("{}: {problem}", .path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with its data.
        problem: Box<CalibError>,
    },
}

/// Check that every value is finite (and positive if `positive`).
pub(crate) fn check_values(what: &'static str, values: &[f64], positive: bool) -> Result<(), CalibError> {
    match values.iter().position(|&v| !v.is_finite() || (positive && v <= 0.0)) {
        Some(index) => Err(CalibError::BadValue { what, index, value: values[index], positive }),
        None => Ok(()),
    }
}
