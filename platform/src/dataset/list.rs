//! The TUM RGB-D text list format shared by `rgb.txt`, `depth.txt`, `groundtruth.txt` and
//! trajectory files, read as TUM's `associate.py` reads it.
//!
//! - Commas and tabs count as spaces; fields are separated by runs of whitespace.
//! - A line whose first character is `#` is a comment; text from a `#` to the end of a line is
//!   dropped as well.
//! - Lines with fewer than two fields are skipped (as `associate.py` does).
//! - The first field is the timestamp in seconds.
//! - Lines before the first data line whose first field is not a number are header lines that
//!   lost their `#` (the real `freiburg1_xyz` lists have one); they are skipped with a warning.
//!   `associate.py` itself would stop there with a `ValueError`. After the first data line such a
//!   line is an error.
//! - A timestamp listed twice keeps its last line, as Python's `dict` does, with a warning.

use std::path::Path;

use crate::error::{read_text, Error, Result, Warning};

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

/// Reads a TUM list file from disk.
pub fn read_file_list(path: &Path) -> Result<FileList> {
    let text = read_text(path)?;
    parse_file_list(path, &text)
}

/// Parses the text of a TUM list file; `path` is used in messages only.
pub fn parse_file_list(path: &Path, text: &str) -> Result<FileList> {
    let mut out = FileList::default();
    let mut index_of: std::collections::HashMap<u64, usize> = std::collections::HashMap::new();
    let mut previous = f64::NEG_INFINITY;
    let mut out_of_order: Option<usize> = None;
    for (i, raw) in text.split('\n').enumerate() {
        let line_no = i + 1;
        let Some(fields) = split_fields(raw) else {
            out.comments.push(raw[1..].trim().to_string());
            continue;
        };
        if fields.len() < 2 {
            continue;
        }
        let stamp = match parse_f64(fields[0]) {
            Some(s) => s,
            None if out.entries.is_empty() => {
                out.warnings.push(Warning::at(
                    path,
                    line_no,
                    format!(
                        "header line without `#` skipped: `{}`",
                        raw.trim().chars().take(60).collect::<String>()
                    ),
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
        if stamp < previous && out_of_order.is_none() {
            out_of_order = Some(line_no);
        }
        previous = stamp;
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
                        fields[0], out.entries[k].line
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
    fn commas_tabs_comments_and_single_fields() {
        let l = parse("# c\n1.0,a\tb\n\n2.0\n 3.5  c # tail\n").unwrap();
        assert_eq!(l.entries.len(), 2);
        assert_eq!(l.entries[0].fields, vec!["a", "b"]);
        assert_eq!(l.entries[1].stamp, 3.5);
        assert_eq!(l.entries[1].fields, vec!["c"]);
        assert_eq!(l.entries[1].line, 5);
        assert_eq!(l.comments, vec!["c"]);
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
