//! Files written whole or not at all: each output goes to a temporary name in its own folder and
//! is renamed over the old file when complete, so that a run that is killed or fails midway
//! leaves the earlier file as it was (a rename within one folder replaces a file at once). A
//! recording, written while a run computes, is `NAME.rrd.partial` until it is finished.
//!
//! The files are not `fsync`ed before the rename: the guarantee is against a run that is killed
//! or fails (the kernel keeps every byte written before the rename, whatever becomes of the
//! process), not against a power cut, as for the recording. An fsync per file cost `paper` about
//! 15 ms a file on this machine's disk (109 files, 1.7 s of writer threads blocked, the last
//! figure's on the run's critical path) for a guarantee nobody asked of regenerable outputs.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name `path` is written under: `.NAME.tmp-PID` in the same folder (hidden, and
/// one per process, so that two runs into one folder do not write the same temporary file).
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// The name a recording has while it is written: `NAME.rrd.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map_or_else(|| "recording.rrd".into(), |n| n.to_os_string());
    name.push(".partial");
    path.with_file_name(name)
}

/// Writes `bytes` to `path` through a temporary file renamed when complete.
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    write_atomic_with(path, |file| file.write_all(bytes.as_ref()))
}

/// Writes `path` with `fill` through a temporary file in the same folder, renamed over `path`
/// when `fill` succeeded and the file is closed; when anything fails the temporary file is
/// removed and `path` is left untouched.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> std::io::Result<()> {
    if is_special(path) {
        let mut file = std::fs::OpenOptions::new().write(true).open(path)?;
        return fill(&mut file);
    }
    let tmp = temporary_path(path);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        fill(&mut file)?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Whether `path` is something other than a regular file or nothing (a device such as
/// `/dev/full`, a pipe): written directly, having no folder to hold a temporary beside it.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// A file that is written under [`partial_path`] while in progress (a recording) and takes its
/// name when [`finish`](InProgress::finish)ed.
#[derive(Debug, Clone)]
pub struct InProgress {
    /// The name it gets when complete.
    pub path: PathBuf,
    /// The name it is written under meanwhile.
    pub partial: PathBuf,
}

impl InProgress {
    pub fn new(path: &Path) -> Self {
        let partial = if is_special(path) { path.to_path_buf() } else { partial_path(path) };
        Self { path: path.to_path_buf(), partial }
    }

    /// Renames the partial file to its final name (the writer must have flushed it first).
    pub fn finish(&self) -> std::io::Result<()> {
        if self.partial == self.path {
            return Ok(());
        }
        std::fs::rename(&self.partial, &self.path)
    }

    /// Removes the partial file, leaving an earlier complete file as it was (nothing worth
    /// keeping was written).
    pub fn discard(&self) -> std::io::Result<()> {
        if self.partial == self.path {
            return Ok(());
        }
        std::fs::remove_file(&self.partial)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("mountfrf_atomic_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_write_that_fails_midway_leaves_the_old_file_untouched() {
        let dir = folder("fail");
        let path = dir.join("fig8.csv");
        std::fs::write(&path, "old, complete\n").unwrap();
        let err = write_atomic_with(&path, |f| {
            f.write_all(b"new, half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "disk full");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old, complete\n");
        assert_eq!(names(&dir), vec!["fig8.csv".to_string()], "no temporary file is left");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_complete_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = folder("ok");
        let path = dir.join("fig8.json");
        std::fs::write(&path, "old").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(names(&dir), vec!["fig8.json".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_recording_is_partial_until_finished() {
        let dir = folder("rrd");
        let path = dir.join("paper.rrd");
        std::fs::write(&path, "complete earlier").unwrap();
        let file = InProgress::new(&path);
        assert_eq!(file.partial, dir.join("paper.rrd.partial"));
        std::fs::write(&file.partial, "half").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "complete earlier");
        file.finish().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "half");
        assert_eq!(names(&dir), vec!["paper.rrd".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
