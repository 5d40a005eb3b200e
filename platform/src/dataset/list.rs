//! The TUM RGB-D text list format shared by `rgb.txt`, `depth.txt`, `groundtruth.txt` and
//! trajectory files, read as TUM's `associate.py` reads it, except where it would take a wrong
//! line silently.
//!
//! - A leading UTF-8 byte-order mark is dropped.
//! - Commas and tabs count as spaces; fields are separated by runs of whitespace.
//! - A line whose first character is `#` is a comment; text from a `#` to the end of a line is
//!   dropped as well. Blank lines are skipped.
//! - The first field is the timestamp in seconds.
//! - Lines before the first data line whose first field is not a number are header lines that
//!   lost their `#` (the real `freiburg1_xyz` lists have one); they are skipped with a warning.
//!   `associate.py` itself would stop there with a `ValueError`. After the first data line such a
//!   line is an error.
//! - A data line with a timestamp and nothing else is an error (`associate.py` skips it
//!   silently, which hides a broken line).
//! - Pose lists ([`parse_file_list`]: `groundtruth.txt`, trajectories): a timestamp listed twice
//!   keeps its last line, as Python's `dict` does, with a warning; timestamps out of order are
//!   sorted, with a warning, as TUM's `associate.py` and evaluation scripts sort them.
//! - Frame lists ([`parse_frame_list`]: `rgb.txt`, `depth.txt`): each data line is
//!   `timestamp filename`, and the timestamps must increase from line to line. A line out of
//!   order, or a timestamp listed twice, is an error naming both lines: the frames are played in
//!   the order of the file, and sorting them behind the user's back would play another sequence
//!   than the one written.

use std::path::Path;

use crate::error::{quoted, read_text, shorten, strip_bom, Error, Result, Warning};

/// One data line of a list file.
#[derive(Debug, Clone, PartialEq)]
pub struct ListEntry {
    /// The timestamp, in seconds.
    pub stamp: f64,
    /// The fields after the timestamp, as written.
    pub fields: Vec<String>,
    /// One-based line number in the file, for messages.
    pub line: usize,
}

/// The data lines of a list file in file order (duplicates removed, last one kept), with the
/// comment lines and the warnings met while reading.
#[derive(Debug, Clone, Default)]
pub struct FileList {
    /// Data lines, in file order.
    pub entries: Vec<ListEntry>,
    /// The comment lines (without their `#`), useful to find out which sequence a file is from.
    pub comments: Vec<String>,
    /// Problems that were worked around.
    pub warnings: Vec<Warning>,
}

impl FileList {
    /// The timestamps, in file order.
    pub fn stamps(&self) -> Vec<f64> {
        self.entries.iter().map(|e| e.stamp).collect()
    }
}

/// Splits one line into fields the way TUM's tools do; `None` for a comment line.
pub(crate) fn split_fields(line: &str) -> Option<Vec<&str>> {
    if line.starts_with('#') {
        return None;
    }
    let content = match line.find('#') {
        Some(i) => &line[..i],
        None => line,
    };
    Some(
        content
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect(),
    )
}

/// Parses a float field the way Python's `float()` accepts the usual forms (`1.5`, `-2e-3`,
/// `nan`, `inf`).
pub(crate) fn parse_f64(field: &str) -> Option<f64> {
    field.parse::<f64>().ok()
}

/// Which rules a list is read with (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rules {
    /// `groundtruth.txt` and trajectories: duplicates and disorder are warnings.
    Poses,
    /// `rgb.txt` and `depth.txt`: `timestamp filename`, strictly increasing.
    Frames,
}

/// The layout of one frame-list line, for messages.
const FRAME_LINE: &str = "`timestamp filename` (2 fields)";

/// Reads a TUM pose list (`groundtruth.txt`, a trajectory) from disk.
pub fn read_file_list(path: &Path) -> Result<FileList> {
    let text = read_text(path)?;
    parse_file_list(path, &text)
}

/// Parses the text of a TUM pose list; `path` is used in messages only.
pub fn parse_file_list(path: &Path, text: &str) -> Result<FileList> {
    parse_list(path, text, Rules::Poses)
}

/// Reads a TUM frame list (`rgb.txt`, `depth.txt`) from disk.
pub fn read_frame_list(path: &Path) -> Result<FileList> {
    let text = read_text(path)?;
    parse_frame_list(path, &text)
}

/// Parses the text of a TUM frame list; `path` is used in messages only.
pub fn parse_frame_list(path: &Path, text: &str) -> Result<FileList> {
    parse_list(path, text, Rules::Frames)
}

fn parse_list(path: &Path, text: &str, rules: Rules) -> Result<FileList> {
    let mut out = FileList::default();
    let mut index_of: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    // The last data line: its timestamp as written, its value and its line.
    let mut previous: Option<(&str, f64, usize)> = None;
    let mut out_of_order: Option<usize> = None;
    for (i, raw) in strip_bom(text).split('\n').enumerate() {
        let line_no = i + 1;
        let Some(fields) = split_fields(raw) else {
            out.comments.push(raw[1..].trim().to_string());
            continue;
        };
        if fields.is_empty() {
            continue;
        }
        let stamp = match parse_f64(fields[0]) {
            Some(s) => s,
            None if out.entries.is_empty() => {
                out.warnings.push(Warning::at(
                    path,
                    line_no,
                    format!("header line without `#` skipped: `{}`", quoted(raw)),
                ));
                continue;
            }
            None => {
                return Err(Error::parse(
                    path,
                    line_no,
                    "a timestamp in seconds as the first field",
                    raw,
                ))
            }
        };
        if !stamp.is_finite() {
            return Err(Error::parse(path, line_no, "a finite timestamp", raw));
        }
        let expected = match rules {
            Rules::Frames => FRAME_LINE,
            Rules::Poses => "a timestamp and the values after it",
        };
        if fields.len() < 2 || (rules == Rules::Frames && fields.len() != 2) {
            return Err(Error::parse(path, line_no, expected, raw));
        }
        if let Some((prev_text, prev, prev_line)) = previous {
            if rules == Rules::Frames && stamp <= prev {
                return Err(Error::parse(
                    path,
                    line_no,
                    format!(
                        "a timestamp later than {} of line {prev_line} (frames are listed in time order)",
                        shorten(prev_text, 30)
                    ),
                    raw,
                ));
            }
            if stamp < prev && out_of_order.is_none() {
                out_of_order = Some(line_no);
            }
        }
        previous = Some((fields[0], stamp, line_no));
        let entry = ListEntry {
            stamp,
            fields: fields[1..].iter().map(|s| s.to_string()).collect(),
            line: line_no,
        };
        // Python's float keys: 0.0 and -0.0 are the same key.
        let key = if stamp == 0.0 { 0 } else { stamp.to_bits() };
        match index_of.get(&key) {
            Some(&k) => {
                out.warnings.push(Warning::at(
                    path,
                    line_no,
                    format!(
                        "timestamp {} already listed on line {}; the later line is kept",
                        shorten(fields[0], 30),
                        out.entries[k].line
                    ),
                ));
                out.entries[k] = entry;
            }
            None => {
                index_of.insert(key, out.entries.len());
                out.entries.push(entry);
            }
        }
    }
    if let Some(line) = out_of_order {
        out.warnings.push(Warning::at(
            path,
            line,
            "timestamps out of order (they are sorted before use)",
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<FileList> {
        parse_file_list(Path::new("test.txt"), text)
    }

    #[test]
    fn commas_tabs_comments_and_blank_lines() {
        let l = parse("# c\n1.0,a\tb\n\n  \t\n 3.5  c # tail\n").unwrap();
        assert_eq!(l.entries.len(), 2);
        assert_eq!(l.entries[0].fields, vec!["a", "b"]);
        assert_eq!(l.entries[1].stamp, 3.5);
        assert_eq!(l.entries[1].fields, vec!["c"]);
        assert_eq!(l.entries[1].line, 5);
        assert_eq!(l.comments, vec!["c"]);
    }

    #[test]
    fn a_timestamp_alone_is_an_error() {
        let e = parse("1.0 a\n2.0\n").unwrap_err().to_string();
        assert_eq!(
            e,
            "test.txt:2: expected a timestamp and the values after it, found `2.0`"
        );
    }

    #[test]
    fn frame_lists_are_two_fields_in_time_order() {
        let frames = |t: &str| parse_frame_list(Path::new("rgb.txt"), t);
        let l = frames("# h\n1.0 rgb/a.png\n2.0 rgb/b.png\n").unwrap();
        assert_eq!(l.entries.len(), 2);
        assert!(l.warnings.is_empty());
        let e = frames("1.0 rgb/a.png\n3.0 rgb/c.png\n2.0 rgb/b.png\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "rgb.txt:3: expected a timestamp later than 3.0 of line 2 (frames are listed in time \
             order), found `2.0 rgb/b.png`"
        );
        let e = frames("1.0 rgb/a.png\n1.0 rgb/b.png\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("rgb.txt:2: expected a timestamp later than 1.0 of line 1"));
        let e = frames("1.0 rgb/my image.png\n").unwrap_err().to_string();
        assert_eq!(
            e,
            "rgb.txt:1: expected `timestamp filename` (2 fields), found `1.0 rgb/my image.png`"
        );
    }

    #[test]
    fn a_byte_order_mark_does_not_drop_the_first_line() {
        let l = parse_frame_list(
            Path::new("rgb.txt"),
            "\u{feff}1.0 rgb/a.png\n2.0 rgb/b.png\n",
        )
        .unwrap();
        assert_eq!(l.stamps(), vec![1.0, 2.0]);
        assert!(l.warnings.is_empty(), "{:?}", l.warnings);
    }

    #[test]
    fn header_without_hash_is_skipped_but_later_text_is_an_error() {
        let l = parse("timestamp filename\n1 a\n").unwrap();
        assert_eq!(l.entries.len(), 1);
        assert_eq!(l.warnings.len(), 1);
        let e = parse("1 a\nx b\n").unwrap_err().to_string();
        assert!(e.contains("test.txt:2"), "{e}");
        assert!(e.contains("expected a timestamp"), "{e}");
    }

    #[test]
    fn duplicates_keep_the_last_line() {
        let l = parse("1 a\n1 b\n2 c\n").unwrap();
        assert_eq!(l.entries.len(), 2);
        assert_eq!(l.entries[0].fields, vec!["b"]);
        assert_eq!(l.warnings.len(), 1);
    }

    #[test]
    fn crlf_and_non_finite_stamps() {
        let l = parse("1 a\r\n2 b\r\n").unwrap();
        assert_eq!(l.entries[1].fields, vec!["b"]);
        assert!(parse("1 a\nnan b\n").is_err());
    }
}
