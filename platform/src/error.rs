//! The one error type of the crate: every error a person sees names the file, the line (when there
//! is one) and what was expected.

use std::borrow::Cow;
use std::fmt;
use std::path::{Path, PathBuf};

/// The most characters of a file's line (or of a value) that a message quotes; longer ones are
/// cut by [`shorten`].
pub const MAX_QUOTED_CHARS: usize = 60;

/// The most characters of a path that a message shows; longer ones are cut by [`shorten`] (a
/// path read from a list can be as long as the list's line).
pub const MAX_PATH_CHARS: usize = 200;

/// `text` as a message quotes it: whole when it has at most `max` characters, else its start
/// and its end around `...`, `max` characters in all (`max` is at least 5), so that a 100 MB
/// line gives a short message.
pub fn shorten(text: &str, max: usize) -> Cow<'_, str> {
    let max = max.max(5);
    let count = text.chars().count();
    if count <= max {
        return Cow::Borrowed(text);
    }
    let keep = max - 3;
    let head = keep - keep / 3;
    let tail = keep - head;
    // Byte offsets of the cuts, found from either end (a long text is not walked twice).
    let start = text.char_indices().nth(head).map_or(text.len(), |(i, _)| i);
    let end = match tail.checked_sub(1) {
        Some(k) => text.char_indices().rev().nth(k).map_or(0, |(i, _)| i),
        None => text.len(),
    };
    Cow::Owned(format!("{}...{}", &text[..start], &text[end..]))
}

/// A path as messages show it: cut to [`MAX_PATH_CHARS`] by [`shorten`].
pub fn shown(path: &Path) -> String {
    shorten(&path.display().to_string(), MAX_PATH_CHARS).into_owned()
}

/// A line of a file as messages quote it: trimmed, cut to [`MAX_QUOTED_CHARS`] by [`shorten`].
pub fn quoted(line: &str) -> String {
    shorten(line.trim(), MAX_QUOTED_CHARS).into_owned()
}

/// `text` without a leading UTF-8 byte-order mark, which some editors write and which would
/// otherwise stick to the first field of the first line.
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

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
    /// A file of one frame of a dataset could not be used: the error on the file, with the
    /// frame it belongs to and the list line that names it.
    Frame {
        /// Position of the frame in the dataset, from 0.
        index: usize,
        /// Its timestamp, seconds.
        stamp: f64,
        /// The list file and one-based line that name the file (`rgb.txt`, `depth.txt`, KITTI's
        /// `times.txt`); `None` where the layout has no list (7-Scenes).
        listed: Option<(PathBuf, usize)>,
        /// The error on the file.
        source: Box<Error>,
    },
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
        Error::Parse {
            path: path.to_path_buf(),
            line,
            expected: expected.into(),
            found: quoted(found),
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
            Error::Io { path, source } => write!(f, "{}: {source}", shown(path)),
            Error::Parse {
                path,
                line,
                expected,
                found,
            } => write!(
                f,
                "{}:{line}: expected {expected}, found `{found}`",
                shown(path)
            ),
            Error::Invalid { path, message } => write!(f, "{}: {message}", shown(path)),
            Error::Data(message) => f.write_str(message),
            Error::Frame {
                index,
                stamp,
                listed,
                source,
            } => {
                write!(f, "{source} (frame {index}, t = {stamp:.6}")?;
                if let Some((list, line)) = listed {
                    let name = list.file_name().map_or_else(
                        || shown(list),
                        |n| shorten(&n.to_string_lossy(), MAX_PATH_CHARS).into_owned(),
                    );
                    write!(f, ", listed at {name}:{line}")?;
                }
                f.write_str(")")
            }
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Frame { source, .. } => Some(source.as_ref()),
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
            Some(line) => write!(f, "{}:{line}: {}", shown(&self.path), self.message),
            None => write!(f, "{}: {}", shown(&self.path), self.message),
        }
    }
}

/// Reads a whole text file, mapping failures to [`Error::Io`] / [`Error::Parse`]; a leading
/// UTF-8 byte-order mark is dropped ([`strip_bom`]).
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let mut text = String::from_utf8(bytes).map_err(|e| {
        let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
        Error::parse(path, line, "UTF-8 text", "invalid UTF-8 bytes")
    })?;
    if strip_bom(&text).len() != text.len() {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_text_is_cut_to_its_start_and_end() {
        assert_eq!(shorten("abc", 5), "abc");
        assert_eq!(shorten("abcdef", 5), "ab...");
        assert_eq!(shorten("abcdefgh", 7), "abc...h");
        assert_eq!(shorten(&"é".repeat(100), 60).chars().count(), 60);
        let long = "a".repeat(40) + &"b".repeat(40);
        let s = shorten(&long, MAX_QUOTED_CHARS);
        assert_eq!(s.chars().count(), MAX_QUOTED_CHARS);
        assert!(
            s.starts_with("aaaa") && s.ends_with("bbbb") && s.contains("..."),
            "{s}"
        );
        let e = Error::parse(Path::new("x.txt"), 3, "a number", &"é".repeat(1000));
        assert!(e.to_string().chars().count() < 100, "{e}");
        let p = PathBuf::from("/d/".to_string() + &"x".repeat(1 << 20) + "/f.png");
        let e = Error::invalid(&p, "bad").to_string();
        assert!(
            e.len() < MAX_PATH_CHARS + 10 && e.ends_with("x/f.png: bad"),
            "{e}"
        );
    }

    #[test]
    fn a_byte_order_mark_is_stripped() {
        assert_eq!(strip_bom("\u{feff}1 a"), "1 a");
        assert_eq!(strip_bom("1 a\u{feff}"), "1 a\u{feff}");
    }
}
