//! A recording whose writing fails midway (a disk that fills up, simulated by a 64 kB tmpfs
//! where this machine lets a test mount one) leaves no `.partial` file: the partial recording
//! is removed with a message that says so, and an earlier complete recording is left as it was.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mountfrf")
}

/// A folder on a tmpfs of `size`, or `None` where mounting one is not allowed (not root).
struct Tiny(PathBuf);

impl Tiny {
    fn mount(name: &str, size: &str) -> Option<Tiny> {
        let dir = std::env::temp_dir().join(format!("mountfrf_full_{name}_{}", std::process::id()));
        std::fs::create_dir_all(&dir).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            std::fs::remove_dir(&dir).ok();
            return None;
        }
        Some(Tiny(dir))
    }
}

impl Drop for Tiny {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
        std::fs::remove_dir(&self.0).ok();
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_recording_that_fills_the_disk_is_removed_and_the_earlier_one_kept() {
    let Some(tiny) = Tiny::mount("sweep", "64k") else {
        eprintln!("no tmpfs can be mounted here (not root): the full-disk case is not simulated");
        return;
    };
    let rrd = tiny.0.join("p.rrd");
    std::fs::write(&rrd, b"an earlier complete recording").unwrap();
    let out = Command::new(bin())
        .args(["sweep", "--model", "data/models/powertrain_3d.toml", "--x-max", "1.5", "--quiet", "--save"])
        .arg(&rrd)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("p.rrd.partial is removed"), "{stderr}");
    assert!(stderr.contains("disk full"), "{stderr}");
    assert_eq!(names(&tiny.0), vec!["p.rrd".to_string()], "no partial file is left");
    assert_eq!(std::fs::read(&rrd).unwrap(), b"an earlier complete recording");
}

#[test]
fn a_study_recording_that_fills_the_disk_leaves_no_partial_file() {
    let Some(tiny) = Tiny::mount("study", "64k") else {
        eprintln!("no tmpfs can be mounted here (not root): the full-disk case is not simulated");
        return;
    };
    let rrd = tiny.0.join("s.rrd");
    let out = Command::new(bin())
        .args(["study", "--system", "b", "--force", "60", "--vary", "m_e_kg=100:160:4", "--check", "residual"])
        .args(["--quiet", "--save"])
        .arg(&rrd)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("s.rrd.partial is removed"), "{stderr}");
    assert!(names(&tiny.0).is_empty(), "nothing is left: {:?}", names(&tiny.0));
}
