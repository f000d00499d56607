//! Sweeps as Slurm job arrays on a real single-node Slurm (issue 7). Needs Debian's
//! slurm-wlm and munge (`.ci/run` installs them) and runs only when asked:
//! `cargo test --release --test it -- --ignored slurm::`. If the daemons cannot start, the
//! test fails with their own log lines; it never skips.

use crate::common::result_tables;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// One cluster at a time: the single-node Slurm of `scripts/slurm-local.sh` listens on
/// fixed ports, so two tests starting one each at once would fight over them.
static ONE_CLUSTER: std::sync::Mutex<()> = std::sync::Mutex::new(());

struct Cluster {
    dir: PathBuf,
    _one: std::sync::MutexGuard<'static, ()>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm-local.sh");
        let o = Command::new("bash").arg(&script).arg("start").env("SLURM_LOCAL_DIR", dir).output().unwrap();
        let c = Cluster { dir: dir.to_path_buf(), _one: one };
        assert!(
            o.status.success(),
            "Slurm did not start:\n{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        c
    }
    fn conf(&self) -> PathBuf {
        self.dir.join("slurm.conf")
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm-local.sh");
        let _ = Command::new("bash").arg(script).arg("stop").env("SLURM_LOCAL_DIR", &self.dir).status();
    }
}

fn gearsweep(c: &Cluster, args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gearsweep"));
    cmd.args(args).env("SLURM_CONF", c.conf());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let o = cmd.output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn job_id(stdout: &str, what: &str) -> String {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(&format!("submitted {what} job ")))
        .unwrap_or_else(|| panic!("no {what} job in {stdout}"))
        .trim()
        .to_string()
}

/// Waits until `id` leaves the queue and returns its final JobState.
fn wait_job(c: &Cluster, id: &str) -> String {
    let t0 = Instant::now();
    loop {
        let q = Command::new("squeue").args(["-h", "-j", id]).env("SLURM_CONF", c.conf()).output().unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(180), "job {id} still queued after 180 s");
        std::thread::sleep(Duration::from_millis(200));
    }
    let o = Command::new("scontrol").args(["-o", "show", "job", id]).env("SLURM_CONF", c.conf()).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    text.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).unwrap_or("?").to_string()
}

const SPEC: &str = r#"name = "slurm-test"
system = "III"
[run]
sample_period = 60
rounds = 8
discard_rounds = 2
[grid]
Omega = { from = 1.0, to = 3.0, n = 5 }
D = [1.43, 1.6]
[outputs]
spectrum = true
"#;

#[test]
#[ignore = "needs slurm-wlm and munge; .ci/run runs it"]
fn job_array_merges_to_the_unsharded_tables_and_failed_shards_resubmit() {
    let (root, cluster, spec) = cluster_with("test", SPEC);
    let s = spec.to_str().unwrap();
    let whole = root.join("whole");
    let (c, _, e) = gearsweep(&cluster, &["run", s, "--out", whole.to_str().unwrap(), "--quiet"], &[]);
    assert_eq!(c, 0, "{e}");

    // The happy path: 3 shards and a merge.
    let out = root.join("array");
    let (c, o, e) = gearsweep(&cluster, &["slurm", s, "--shards", "3", "--out", out.to_str().unwrap(), "--submit"], &[]);
    assert_eq!(c, 0, "{e}");
    let array = job_id(&o, "array");
    let merge = job_id(&o, "merge");
    assert_eq!(wait_job(&cluster, &merge), "COMPLETED");
    assert_eq!(wait_job(&cluster, &array), "COMPLETED");
    assert_eq!(result_tables(&out), result_tables(&whole), "merged Slurm tables differ from the single-process run");
    // and the merged directory verifies beside its slurm/ and shards/ (issue 15)
    let (c, o, e) = gearsweep(&cluster, &["verify", out.to_str().unwrap()], &[]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("identical bit for bit"), "{o}");

    // The failure path: shard 1 fails, the merge is cancelled, inspect names the shard,
    // a resubmission runs only that shard and completes.
    let out2 = root.join("failing");
    let (c, o, e) = gearsweep(
        &cluster,
        &["slurm", s, "--shards", "3", "--out", out2.to_str().unwrap(), "--submit"],
        &[("GEARSWEEP_TEST_FAIL_SHARD", "1")],
    );
    assert_eq!(c, 0, "{e}");
    let merge = job_id(&o, "merge");
    let state = wait_job(&cluster, &merge);
    assert_eq!(state, "CANCELLED", "the merge of a failed array must be cancelled, not left pending");
    let (c, o, _) = gearsweep(&cluster, &["inspect", out2.to_str().unwrap()], &[]);
    assert_eq!(c, 0);
    assert!(o.contains("shard 1") && o.contains("unfinished shards: 1"), "{o}");
    assert!(!out2.join("runs.parquet").exists());
    let (c, o, e) = gearsweep(&cluster, &["slurm", s, "--shards", "3", "--out", out2.to_str().unwrap(), "--submit"], &[]);
    assert_eq!(c, 0, "{e}");
    assert!(o.contains("shards to run [1] of 3"), "{o}");
    assert_eq!(wait_job(&cluster, &job_id(&o, "merge")), "COMPLETED");
    assert_eq!(result_tables(&out2), result_tables(&whole));
    let (_, o, _) = gearsweep(&cluster, &["inspect", out2.to_str().unwrap()], &[]);
    assert!(o.contains("all shards complete; merged"), "{o}");
    drop(cluster);
    let _ = std::fs::remove_dir_all(&root);
}

/// Issue 24: a `[refine]` spec runs as one array per level, each planned by the merge
/// of the levels before (afterok chain), to the tables of a single-process run.

#[test]
#[ignore = "needs slurm-wlm and munge; .ci/run runs it"]
fn refinement_levels_run_as_chained_arrays_issue_24() {
    // the refinement tests' line, 2 levels
    let (root, cluster, spec) = cluster_with("refine", &crate::refine::LINE.replace("levels = 3", "levels = 2"));
    let s = spec.to_str().unwrap();
    let whole = root.join("whole");
    let (c, _, e) = gearsweep(&cluster, &["run", s, "--out", whole.to_str().unwrap(), "--quiet"], &[]);
    assert_eq!(c, 0, "{e}");
    let out = root.join("array");
    let (c, o, e) = gearsweep(&cluster, &["slurm", s, "--shards", "2", "--out", out.to_str().unwrap(), "--submit"], &[]);
    assert_eq!(c, 0, "{e}");
    let last = job_id(&o, "level 2 merge");
    assert_eq!(wait_job(&cluster, &last), "COMPLETED", "{o}");
    for what in ["array", "merge", "level 1 array", "level 1 merge", "level 2 array"] {
        assert_eq!(wait_job(&cluster, &job_id(&o, what)), "COMPLETED", "{what}");
    }
    assert_eq!(result_tables(&out), result_tables(&whole), "the chained Slurm levels differ from the single-process run");
    let (c, o, e) = gearsweep(&cluster, &["verify", out.to_str().unwrap()], &[]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("every level re-derived from the rows"), "{o}");
    drop(cluster);
    let _ = std::fs::remove_dir_all(&root);
}

/// Issue 39: a `[continue]` spec's branches run in their shards (one chain each) and the
/// merge gives the single-process run's `branches.parquet`, bit for bit; the merged
/// directory verifies (its sampled points re-derived from their bases).
#[test]
#[ignore = "needs slurm-wlm and munge; .ci/run runs it"]
fn continuation_shards_merge_to_the_unsharded_branches_issue_39() {
    let (root, cluster, spec) = cluster_with(
        "continue",
        "name = \"slurm-continue\"\nsystem = \"II\"\n[params]\nD = 1.5\ne_p = 0.0\ne_g = 0.0\n[run]\ntransient = 400\nrecord = 64\n\
         [grid]\nOmega = [1.84, 1.86]\n[continue]\nparameter = \"Omega\"\nrange = [1.80, 1.95]\nds = 0.005\nsegments = 2\nmax_points = 3\n",
    );
    let s = spec.to_str().unwrap();
    let whole = root.join("whole");
    let (c, _, e) = gearsweep(&cluster, &["run", s, "--out", whole.to_str().unwrap(), "--quiet"], &[]);
    assert_eq!(c, 0, "{e}");
    let (b, _) = gearsweep::store::read_parquet(&whole.join("branches.parquet")).unwrap();
    let rows = gearsweep::store::branches::read(&b).unwrap();
    assert_eq!(rows.iter().filter(|r| r.index == Some(0)).count(), 2, "a branch from each job: {rows:?}");
    let out = root.join("array");
    let (c, o, e) = gearsweep(&cluster, &["slurm", s, "--shards", "2", "--out", out.to_str().unwrap(), "--submit"], &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(wait_job(&cluster, &job_id(&o, "merge")), "COMPLETED");
    assert_eq!(result_tables(&out), result_tables(&whole), "merged branches differ from the single-process run");
    let (c, o, e) = gearsweep(&cluster, &["verify", out.to_str().unwrap()], &[]);
    assert_eq!(c, 0, "{o}{e}");
    assert!(o.contains("branches  2 starts re-run"), "{o}");
    drop(cluster);
    let _ = std::fs::remove_dir_all(&root);
}

/// A fresh directory for a Slurm test named `name`, its cluster, and `spec` written there.
fn cluster_with(name: &str, spec: &str) -> (std::path::PathBuf, Cluster, std::path::PathBuf) {
    let root = std::env::temp_dir().join(format!("gearsweep-slurm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let cluster = Cluster::start(&root.join("slurm"));
    let path = root.join("spec.toml");
    std::fs::write(&path, spec).unwrap();
    (root, cluster, path)
}
