//! Box files, one row a frame, as the OTB and TLP benchmarks write them.
//!
//! - OTB: `x,y,w,h` (top-left corner and size, pixels), separated by commas, tabs or spaces
//!   (any mix); `NaN` fields mark a frame without the target.
//! - TLP: `frame,x,y,w,h,lost`, frames numbered from 1 (or any first number) without gaps;
//!   `lost = 1` marks a frame without the target.
//!
//! A box of zero width or height (`0,0,0,0`, what `slam track-object --out` writes for a lost
//! frame) is also a frame without a box. Blank lines are allowed only at the end of the file.

use std::fmt::Write as _;
use std::path::Path;

use slam_core::object::ObjectBox;

use crate::error::{strip_bom, Error, Result};

/// What a row must look like, for messages.
const EXPECTED: &str = "4 numbers `x,y,w,h` (OTB) or 6 `frame,x,y,w,h,lost` (TLP), separated by commas, tabs or spaces";

/// Reads a box file (see the module documentation): one entry a row, `None` for a frame
/// without a box.
pub fn read_rects(path: &Path) -> Result<Vec<Option<ObjectBox>>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| Error::invalid(path, "not UTF-8 text (expected rows of numbers)"))?;
    parse_rects(path, &text)
}

/// Parses the text of a box file read from `path` (named in errors with the one-based line).
pub fn parse_rects(path: &Path, text: &str) -> Result<Vec<Option<ObjectBox>>> {
    let text = strip_bom(text);
    let lines: Vec<&str> = text.lines().collect();
    let last = lines
        .iter()
        .rposition(|l| !l.trim().is_empty())
        .map_or(0, |i| i + 1);
    let mut out = Vec::with_capacity(last);
    let mut tlp_first: Option<i64> = None;
    for (i, line) in lines.iter().take(last).enumerate() {
        let n = i + 1;
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        let num = |s: &str| -> Result<f64> {
            let v: f64 = s
                .parse()
                .map_err(|_| Error::parse(path, n, EXPECTED, line))?;
            if v.is_infinite() {
                return Err(Error::parse(path, n, "finite numbers (or NaN)", line));
            }
            Ok(v)
        };
        let (coords, lost) = match fields.as_slice() {
            [] => return Err(Error::parse(path, n, EXPECTED, line)),
            [x, y, w, h] => ([num(x)?, num(y)?, num(w)?, num(h)?], false),
            [f, x, y, w, h, l] => {
                let frame = num(f)?;
                if frame.fract() != 0.0 || frame.is_nan() {
                    return Err(Error::parse(path, n, "a whole frame number first", line));
                }
                // A whole number of at most 2^53 in magnitude: exact.
                let frame = frame as i64;
                let first = *tlp_first.get_or_insert(frame);
                let want = first + i64::try_from(i).unwrap_or(i64::MAX);
                if frame != want {
                    return Err(Error::parse(
                        path,
                        n,
                        format!("frame number {want} (TLP rows are consecutive)"),
                        line,
                    ));
                }
                let lost = match *l {
                    "0" => false,
                    "1" => true,
                    _ => return Err(Error::parse(path, n, "lost flag 0 or 1 last", line)),
                };
                ([num(x)?, num(y)?, num(w)?, num(h)?], lost)
            }
            _ => return Err(Error::parse(path, n, EXPECTED, line)),
        };
        if tlp_first.is_some() && fields.len() == 4 {
            return Err(Error::parse(path, n, "6 fields like the rows above", line));
        }
        let [x, y, w, h] = coords;
        let absent = lost || coords.iter().any(|v| v.is_nan()) || w <= 0.0 || h <= 0.0;
        out.push((!absent).then(|| ObjectBox::new(x as f32, y as f32, w as f32, h as f32)));
    }
    if out.is_empty() {
        return Err(Error::invalid(
            path,
            format!("no rows (expected {EXPECTED})"),
        ));
    }
    Ok(out)
}

/// One `x,y,w,h` row a frame (two decimals), `0,0,0,0` for a frame without a box.
pub fn format_rects(boxes: &[Option<ObjectBox>]) -> String {
    let mut s = String::with_capacity(boxes.len() * 28);
    for b in boxes {
        match b {
            Some(b) => {
                let _ = writeln!(s, "{:.2},{:.2},{:.2},{:.2}", b.x, b.y, b.width, b.height);
            }
            None => s.push_str("0,0,0,0\n"),
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("seq/groundtruth_rect.txt")
    }

    #[test]
    fn both_row_formats_and_every_separator() {
        let otb = "10,20,30,40\n11\t21\t31\t41\n12 22 32 42\n13, 23,\t33 43\nNaN,NaN,NaN,NaN\n0,0,0,0\n\n";
        let r = parse_rects(p(), otb).unwrap();
        assert_eq!(r.len(), 6);
        assert_eq!(r[0], Some(ObjectBox::new(10.0, 20.0, 30.0, 40.0)));
        assert_eq!(r[3], Some(ObjectBox::new(13.0, 23.0, 33.0, 43.0)));
        assert_eq!((r[4], r[5]), (None, None));
        let tlp = "1,539,253,355,255,0\n2,534,249,357,256,0\n3,530,245,358,257,1\n";
        let r = parse_rects(p(), tlp).unwrap();
        assert_eq!(r[1], Some(ObjectBox::new(534.0, 249.0, 357.0, 256.0)));
        assert_eq!(r[2], None);
        // Written rows read back.
        let back = parse_rects(p(), &format_rects(&r)).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn malformed_lines_name_the_file_and_line() {
        for (text, line) in [
            ("1,2,3,4\n1,2,3\n", 2),
            ("1,2,3,4\n1,2,x,4\n", 2),
            ("1,2,3,4\n\n1,2,3,4\n", 2),
            ("1,5,5,5,5,0\n3,5,5,5,5,0\n", 2),
            ("1,5,5,5,5,0\n2,5,5,5,5,7\n", 2),
            ("1,5,5,5,5,0\n5,5,5,5\n", 2),
            ("1,2,3,inf\n", 1),
        ] {
            let e = parse_rects(p(), text).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("seq/groundtruth_rect.txt:{line}: expected")),
                "{text:?}: {e}"
            );
        }
        let e = parse_rects(p(), "\n\n").unwrap_err().to_string();
        assert!(e.contains("no rows"), "{e}");
    }
}
