//! Errors for input files, with the file, the line and the field they concern.

use std::fmt;
use std::path::{Path, PathBuf};

use toml::de::{DeTable, DeValue};

/// Where in an input file a problem is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file.
    pub path: PathBuf,
    /// 1-based line, when known.
    pub line: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}", self.path.display()),
            None => write!(f, "{}", self.path.display()),
        }
    }
}

/// A bad scenario or frame-model file.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{}: cannot read the file: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// The file is not valid TOML, has an unknown key, or a value of the wrong type.
    #[error("{at}: {message}")]
    Syntax {
        /// Where.
        at: Location,
        /// What the parser said.
        message: String,
    },
    /// A value is well-formed but not acceptable.
    #[error("{at}: field `{field}`: {problem}; expected {expected}")]
    Invalid {
        /// Where.
        at: Location,
        /// The dotted path of the field, e.g. `holes[2].radius_mm`.
        field: String,
        /// What is wrong.
        problem: String,
        /// What would be acceptable.
        expected: String,
    },
}

/// The text of an input file, kept to turn byte offsets and field paths into line numbers.
pub struct SourceText<'a> {
    /// The file.
    pub path: &'a Path,
    /// Its contents.
    pub text: &'a str,
}

impl SourceText<'_> {
    /// 1-based line of a byte offset.
    pub fn line_of_offset(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())].bytes().filter(|&b| b == b'\n').count() + 1
    }

    /// Deserialise the whole file into `T`, turning the parser's error into an [`InputError`].
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, InputError> {
        toml::from_str(self.text).map_err(|e| {
            let message = e.message().trim().to_string();
            let line = e.span().map(|s| self.unknown_key_line(&message, s.start).unwrap_or_else(|| self.line_of_offset(s.start)));
            InputError::Syntax { at: Location { path: self.path.to_path_buf(), line }, message }
        })
    }

    /// For an "unknown field `key`" error whose span covers a whole table (as for tagged enums),
    /// the line within that table where `key` is written.
    fn unknown_key_line(&self, message: &str, table_start: usize) -> Option<usize> {
        let key = message.strip_prefix("unknown field `")?.split('`').next()?;
        let first = self.line_of_offset(table_start);
        self.text
            .lines()
            .enumerate()
            .skip(first - 1)
            .find(|(_, l)| l.trim_start().strip_prefix(key).is_some_and(|rest| rest.trim_start().starts_with('=')))
            .map(|(i, _)| i + 1)
    }

    /// The line where the field at a dotted path (`a.b[2].c`) is written, or the deepest parent
    /// that is written, when the field itself was left to its default.
    pub fn line_of_field(&self, field: &str) -> Option<usize> {
        let doc = DeTable::parse(self.text).ok()?;
        let mut table = doc.get_ref();
        let mut best = None;
        let mut value: Option<&DeValue> = None;
        for part in field.split('.') {
            let (key, index) = match part.split_once('[') {
                Some((k, rest)) => (k, rest.trim_end_matches(']').parse::<usize>().ok()),
                None => (part, None),
            };
            if let Some(v) = value {
                match v {
                    DeValue::Table(t) => table = t,
                    _ => break,
                }
            }
            let Some((k, v)) = table.iter().find(|(k, _)| k.get_ref().as_ref() == key) else { break };
            best = Some(self.line_of_offset(k.span().start));
            let mut v = v;
            if let Some(i) = index {
                match v.get_ref() {
                    DeValue::Array(items) if i < items.len() => {
                        v = &items[i];
                        best = Some(self.line_of_offset(v.span().start));
                    }
                    _ => break,
                }
            }
            value = Some(v.get_ref());
        }
        best
    }

    /// An [`InputError::Invalid`] for `field`, located at its line.
    pub fn invalid(&self, field: impl Into<String>, problem: impl Into<String>, expected: impl Into<String>) -> InputError {
        let field = field.into();
        InputError::Invalid {
            at: Location { path: self.path.to_path_buf(), line: self.line_of_field(&field) },
            field,
            problem: problem.into(),
            expected: expected.into(),
        }
    }
}

/// The largest input file read, bytes: far beyond any scenario, frame model or drawing (a phone
/// frame's DXF is a few MB), and small enough that parsing it stays within a few GB of memory.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// Read a file's bytes: a regular file (not a directory, nor a device that reads forever) of at
/// most [`MAX_INPUT_BYTES`].
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, InputError> {
    let io = |error| InputError::Io { path: path.to_path_buf(), error };
    let md = std::fs::metadata(path).map_err(io)?;
    if !md.is_file() {
        return Err(io(std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file")));
    }
    if md.len() > MAX_INPUT_BYTES {
        return Err(io(std::io::Error::new(std::io::ErrorKind::InvalidData, format!("{} bytes, more than the {MAX_INPUT_BYTES} an input file may have", md.len()))));
    }
    std::fs::read(path).map_err(io)
}

/// Read a file (as [`read_bytes`]) into a string.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    String::from_utf8(read_bytes(path)?).map_err(|e| InputError::Io { path: path.to_path_buf(), error: std::io::Error::new(std::io::ErrorKind::InvalidData, format!("not UTF-8 text ({e})")) })
}
