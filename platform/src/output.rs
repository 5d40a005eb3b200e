//! Output files, written whole or not at all, and output paths checked before any work.
//!
//! Every file the commands write (trajectories, keyframes, `stats.csv`, `.bt`, PLY, SVG,
//! the lists and images of `slam synth`) goes through [`Staged`] or [`write_file`]: the bytes
//! are written to a temporary name in the destination's folder (`.NAME.PID.partial`) and the
//! file is renamed to its name only when every byte is written. A write that fails (a full
//! disk, a quota, as the file system reports it at write time; files are not synced) removes the temporary file, so a failed command leaves no truncated file,
//! and a file of an earlier run keeps its old content. A destination that exists and is not
//! a regular file (`/dev/stdout`, a pipe) is written directly, as renaming over it would
//! replace it.
//!
//! [`prepare_file`] and [`prepare_dir`] check an output path before the work that fills it:
//! they create the missing parent folders, refuse a destination that is a folder, and prove
//! that the folder takes new files by creating and removing a probe file.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// True when `path` exists and is not a regular file (a device, a pipe, a socket): such a
/// destination is written in place.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// The temporary name of `path`: `.NAME.PID.partial` in the same folder.
fn temporary_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    path.with_file_name(format!(".{name}.{}.partial", std::process::id()))
}

/// The folder a file `path` is written into (`.` for a bare file name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The folders a check created ([`prepare_file`], [`prepare_dir`]). Dropped without
/// [`Created::keep`], after an error, it removes those still empty, so that a failed command
/// leaves no empty folder behind.
#[must_use = "dropping it removes the folders it created; call keep() once the outputs are written"]
#[derive(Debug, Default)]
pub struct Created(Vec<PathBuf>);

impl Created {
    /// Keeps the folders (the outputs are written).
    pub fn keep(mut self) {
        self.0.clear();
    }
}

impl Drop for Created {
    fn drop(&mut self) {
        // Deepest first; a folder that is not empty stays.
        for d in &self.0 {
            let _ = std::fs::remove_dir(d);
        }
    }
}

/// Creates `dir` and its parents, then proves that it takes new files.
fn writable_dir(dir: &Path, flag: &str) -> Result<Created> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::invalid(
            dir,
            format!("{flag}: is not a folder (expected a folder to write into)"),
        ));
    }
    let mut created = Created::default();
    let mut p = dir;
    while !p.exists() {
        created.0.push(p.to_path_buf());
        match p.parent() {
            Some(q) if !q.as_os_str().is_empty() => p = q,
            _ => break,
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| {
        Error::invalid(dir, format!("{flag}: cannot create the output folder: {e}"))
    })?;
    let probe = dir.join(format!(".slam-write-probe.{}", std::process::id()));
    File::create(&probe).map_err(|e| {
        Error::invalid(
            dir,
            format!("{flag}: cannot write into the output folder: {e}"),
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(created)
}

/// Checks the output file `path` of the flag `flag` (for messages, e.g. `--out`) before any
/// work: creates its missing parent folders, refuses a folder, and checks that its folder
/// takes new files. Nothing is left behind but the created folders, which the returned
/// [`Created`] removes again unless kept.
pub fn prepare_file(path: &Path, flag: &str) -> Result<Created> {
    if path.is_dir() {
        return Err(Error::invalid(
            path,
            format!("{flag}: is a folder (expected a file name)"),
        ));
    }
    if is_special(path) {
        return Ok(Created::default());
    }
    writable_dir(parent_of(path), flag)
}

/// [`prepare_file`] for an optional output (`--cloud`, `--plot`, `--preview`): nothing to check
/// and no folder created when `None`.
pub fn prepare_optional(path: Option<&Path>, flag: &str) -> Result<Created> {
    path.map_or_else(|| Ok(Created::default()), |p| prepare_file(p, flag))
}

/// Checks the output folder `dir` of the flag `flag` before any work: creates it (and its
/// parents) when missing, checks that it takes new files, and that none of `files` (names in
/// it) is a folder. The returned [`Created`] removes the created folders again unless kept.
pub fn prepare_dir(dir: &Path, flag: &str, files: &[&str]) -> Result<Created> {
    let created = writable_dir(dir, flag)?;
    for name in files {
        let p = dir.join(name);
        if p.is_dir() {
            return Err(Error::invalid(
                &p,
                format!("{flag}: is a folder, where the output file {name} goes"),
            ));
        }
    }
    Ok(created)
}

/// Output files written to temporary names and renamed together by [`Staged::commit`].
/// Dropped without a commit (after an error), it removes its temporary files.
#[derive(Debug, Default)]
pub struct Staged {
    /// (temporary name, final name); the temporary name is `None` for a file written in place.
    files: Vec<(Option<PathBuf>, PathBuf)>,
}

impl Staged {
    /// No file yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes `bytes` as the future content of `path`.
    pub fn write(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        self.write_with(path, |w| w.write_all(bytes))
    }

    /// Writes the future content of `path` with `fill`, which gets the open file. A failure
    /// of `fill` removes the temporary file and is returned as an error naming `path`.
    pub fn write_with(
        &mut self,
        path: &Path,
        fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<()> {
        if is_special(path) {
            let mut f = File::create(path).map_err(|e| Error::io(path, e))?;
            fill(&mut f)
                .and_then(|()| f.flush())
                .map_err(|e| Error::io(path, e))?;
            self.files.push((None, path.to_path_buf()));
            return Ok(());
        }
        let tmp = temporary_name(path);
        // Registered first, so that the temporary file is removed whatever happens next.
        self.files.push((Some(tmp.clone()), path.to_path_buf()));
        let mut f = File::create(&tmp).map_err(|e| Error::io(path, e))?;
        let mut w = std::io::BufWriter::new(&mut f);
        fill(&mut w)
            .and_then(|()| w.flush())
            .map_err(|e| Error::io(path, e))?;
        Ok(())
    }

    /// Renames every file to its name; returns the names in the order they were written.
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        let files = std::mem::take(&mut self.files);
        let mut done = Vec::with_capacity(files.len());
        let mut pending = files.into_iter();
        while let Some((tmp, path)) = pending.next() {
            if let Some(tmp) = &tmp {
                if let Err(e) = std::fs::rename(tmp, &path) {
                    // Put back what is still temporary, for Drop to remove.
                    self.files.push((Some(tmp.clone()), path.clone()));
                    self.files.extend(pending);
                    return Err(Error::io(&path, e));
                }
            }
            done.push(path);
        }
        Ok(done)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            if let Some(tmp) = tmp {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

/// Writes `bytes` to `path` whole or not at all (see the module documentation).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut staged = Staged::new();
    staged.write(path, bytes)?;
    staged.commit().map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("platform-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_leaves_no_file_and_keeps_the_old_one() {
        let dir = scratch("fail");
        let old = dir.join("trajectory.txt");
        std::fs::write(&old, "old run\n").unwrap();
        let mut staged = Staged::new();
        staged.write(&old, b"new trajectory\n").unwrap();
        let kf = dir.join("keyframes.txt");
        let e = staged
            .write_with(&kf, |w| {
                w.write_all(b"half of the keyf")?;
                Err(std::io::Error::from(std::io::ErrorKind::StorageFull))
            })
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&kf.display().to_string()), "{e}");
        drop(staged);
        assert_eq!(entries(&dir), vec!["trajectory.txt".to_string()]);
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "old run\n");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_full_device_is_written_in_place_and_reported() {
        // /dev/full takes no byte: the error must come back, and /dev must stay untouched.
        let p = Path::new("/dev/full");
        if !p.exists() {
            return;
        }
        let e = write_file(p, &[0u8; 1 << 16]).unwrap_err().to_string();
        assert!(e.starts_with("/dev/full: "), "{e}");
        assert!(!temporary_name(p).exists());
    }

    #[test]
    fn commit_renames_everything_and_leaves_no_temporary() {
        let dir = scratch("commit");
        let mut staged = Staged::new();
        staged.write(&dir.join("a.txt"), b"a").unwrap();
        staged.write(&dir.join("b.txt"), b"b").unwrap();
        assert_eq!(entries(&dir).len(), 2, "{:?}", entries(&dir));
        assert!(!dir.join("a.txt").exists());
        let done = staged.commit().unwrap();
        assert_eq!(done, vec![dir.join("a.txt"), dir.join("b.txt")]);
        assert_eq!(
            entries(&dir),
            vec!["a.txt".to_string(), "b.txt".to_string()]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn prepare_creates_parents_and_refuses_folders_and_files_as_folders() {
        let dir = scratch("prepare");
        let bt = dir.join("missing/deeper/m.bt");
        let created = prepare_file(&bt, "--out").unwrap();
        assert!(bt.parent().unwrap().is_dir());
        assert!(entries(bt.parent().unwrap()).is_empty());
        // Dropped (a failed command): the folders go again.
        drop(created);
        assert!(!dir.join("missing").exists());
        prepare_file(&bt, "--out").unwrap().keep();
        assert!(bt.parent().unwrap().is_dir());
        let e = prepare_file(&dir, "--out")
            .map(Created::keep)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--out: is a folder"), "{e}");
        std::fs::write(dir.join("file"), "").unwrap();
        let e = prepare_dir(&dir.join("file/run"), "--out", &[])
            .map(Created::keep)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--out: cannot create the output folder"), "{e}");
        std::fs::create_dir_all(dir.join("run/stats.csv")).unwrap();
        let e = prepare_dir(&dir.join("run"), "--out", &["stats.csv"])
            .map(Created::keep)
            .unwrap_err()
            .to_string();
        assert!(e.contains("where the output file stats.csv goes"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
