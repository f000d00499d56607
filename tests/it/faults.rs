//! Faults during a run (issue 6): the lock file, a stale lock, and a disk that fills up.

use crate::common::result_tables;
use crate::common::{bin, run, tmp};
use std::path::{Path, PathBuf};
use std::process::Command;

fn spec(dir: &Path, n: u32, system: &str, extra: &str) -> PathBuf {
    let p = dir.join("spec.toml");
    std::fs::write(
        &p,
        format!("name = \"f\"\nsystem = \"{system}\"\n[run]\nsample_period = 100\ntransient = 5\nrecord = 10\nrounds = 12\ndiscard_rounds = 2\n{extra}[grid]\nOmega = {{ from = 0.5, to = 4.0, n = {n} }}\n"),
    )
    .unwrap();
    p
}

/// Whether this process runs as root (effective uid 0, from /proc/self/status).
pub(crate) fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| t.lines().find(|l| l.starts_with("Uid:")).map(|l| l.split_whitespace().nth(2) == Some("0")))
        .unwrap_or(false)
}

/// For a test that needs root (a mount): false, with the skip and its reason printed,
/// when this process is not root (CI runs such tests as root).
pub(crate) fn root_or_skip(test: &str, needs: &str) -> bool {
    if is_root() {
        return true;
    }
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "skipped {test}: {needs} needs root (CI runs it as root)");
    false
}

#[test]
fn a_second_process_is_refused_and_named() {
    let d = tmp("lock");
    let s = spec(&d, 400, "II", "");
    let out = d.join("out");
    let mut first = bin().args(["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while !out.join(".lock").exists() && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let (c, _, e) = run(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume", "--quiet"]);
    let _ = first.kill();
    let _ = first.wait();
    assert_eq!(c, 2, "{e}");
    assert!(e.contains(&format!("in use by process {}", first.id())), "{e}");
}

#[test]
fn a_stale_lock_of_a_dead_process_is_taken_over() {
    let d = tmp("stale");
    let s = spec(&d, 4, "II", "");
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A pid that is not running: a child that has exited.
    let mut dead = Command::new("true").spawn().unwrap();
    let pid = dead.id();
    dead.wait().unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    std::fs::write(out.join(".lock"), format!("{pid} {}\n", host.trim())).unwrap();
    let (c, _, e) = run(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("stale lock"), "{e}");
    assert!(!out.join(".lock").exists(), "the lock is released at the end");
    assert!(out.join("runs.parquet").exists());
}

/// A size-limited tmpfs: the run fails with a clear message, earlier parts stay
/// readable, and after the filesystem grows `--resume` completes with the same tables
/// as an uninterrupted run.
#[test]
fn disk_full_is_a_clear_error_and_resume_completes_after_space_returns() {
    let d = tmp("diskfull");
    let s = spec(&d, 200, "III", "");
    let whole = d.join("whole");
    let (c, _, e) = run(&["run", s.to_str().unwrap(), "--out", whole.to_str().unwrap(), "--quiet"]);
    assert_eq!(c, 0, "{e}");
    let mnt = d.join("small");
    std::fs::create_dir_all(&mnt).unwrap();
    // Mounting a tmpfs needs root: a user without it skips this one case, saying so;
    // CI runs as root, where a failed mount is a failure.
    if !root_or_skip("disk_full_is_a_clear_error_and_resume_completes_after_space_returns", "mounting a size-limited tmpfs") {
        return;
    }
    let st = Command::new("mount").args(["-t", "tmpfs", "-o", "size=2m", "tmpfs", mnt.to_str().unwrap()]).output().unwrap();
    assert!(st.status.success(), "cannot mount a test tmpfs as root: {}", String::from_utf8_lossy(&st.stderr));
    let out = mnt.join("out");
    let (c, _, e) = run(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let parts: Vec<PathBuf> = std::fs::read_dir(out.join(".parts"))
        .map(|r| r.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "parquet")).collect())
        .unwrap_or_default();
    let check = || {
        assert_eq!(c, 1, "{e}");
        assert!(e.contains("No space left on device"), "{e}");
        assert!(e.contains("--resume"), "{e}");
        assert!(!parts.is_empty(), "no part was written before the disk filled: make the tmpfs larger");
        for p in &parts {
            gearsweep::store::read_parquet(p).unwrap_or_else(|er| panic!("part {} unreadable: {er}", p.display()));
        }
        let st = Command::new("mount").args(["-o", "remount,size=200m", mnt.to_str().unwrap()]).status().unwrap();
        assert!(st.success());
        let (c, _, e) = run(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume", "--quiet"]);
        assert_eq!(c, 0, "{e}");
        assert_eq!(result_tables(&out), result_tables(&whole));
    };
    let r = std::panic::catch_unwind(check);
    let _ = Command::new("umount").arg(&mnt).status();
    if let Err(p) = r {
        std::panic::resume_unwind(p);
    }
}
