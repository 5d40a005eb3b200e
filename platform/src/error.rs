//! The one error type of the crate: every error a person sees names the file, the line (when there
//! is one) and what was expected.

use std::fmt;
use std::path::{Path, PathBuf};

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong while reading datasets, decoding images or evaluating trajectories.
#[derive(Debug)]
pub enum Error {
    /// A file could not be opened, read or written.
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// A text file has a line that does not match its format.
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// One-based line number.
        line: usize,
        /// What the format asks for at this place.
        expected: String,
        /// What the line holds instead (shortened when long).
        found: String,
    },
    /// A file is readable but its content is unusable (a truncated PNG, the wrong bit depth, a
    /// matrix that is not a pose, ...).
    Invalid {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The inputs are individually fine but cannot be used together (no common timestamps,
    /// too few pairs, an unknown preset, ...).
    Data(String),
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// A parse error at `path:line`.
    pub fn parse(path: &Path, line: usize, expected: impl Into<String>, found: &str) -> Self {
        let found = found.trim();
        let found = if found.chars().count() > 60 {
            let short: String = found.chars().take(57).collect();
            format!("{short}...")
        } else {
            found.to_string()
        };
        Error::Parse {
            path: path.to_path_buf(),
            line,
            expected: expected.into(),
            found,
        }
    }

    /// An unusable file.
    pub fn invalid(path: &Path, message: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// Inputs that cannot be used together.
    pub fn data(message: impl Into<String>) -> Self {
        Error::Data(message.into())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Error::Parse {
                path,
                line,
                expected,
                found,
            } => write!(
                f,
                "{}:{line}: expected {expected}, found `{found}`",
                path.display()
            ),
            Error::Invalid { path, message } => write!(f, "{}: {message}", path.display()),
            Error::Data(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// A problem that does not stop the work but that a person should hear about (a duplicate stamp,
/// a header line without `#`, a NaN row that was skipped, ...).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Warning {
    /// The file concerned.
    pub path: PathBuf,
    /// One-based line number, when the warning is about one line.
    pub line: Option<usize>,
    /// What happened and what was done about it.
    pub message: String,
}

impl Warning {
    /// A warning about one line of `path`.
    pub fn at(path: &Path, line: usize, message: impl Into<String>) -> Self {
        Warning {
            path: path.to_path_buf(),
            line: Some(line),
            message: message.into(),
        }
    }

    /// A warning about `path` as a whole.
    pub fn file(path: &Path, message: impl Into<String>) -> Self {
        Warning {
            path: path.to_path_buf(),
            line: None,
            message: message.into(),
        }
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: {}", self.path.display(), self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

/// Reads a whole text file, mapping failures to [`Error::Io`] / [`Error::Invalid`].
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
        Error::parse(path, line, "UTF-8 text", "invalid UTF-8 bytes")
    })
}
