//! The one place the engine reads a test's environment. Integration tests drive the
//! real binary, so the faults they need (a job that panics, a run interrupted after
//! N jobs, a Slurm shard that fails) are asked for through these variables; nothing
//! else in `src/` reads one, and without them the engine runs as if this module did
//! not exist.

/// The job with this id panics (a panic must become a row, not a crash).
pub const PANIC_ENV: &str = "GEARSWEEP_TEST_PANIC_JOB";

/// After this many jobs are written to rows the run behaves as if SIGINT arrived
/// (to leave parts behind deterministically, for the truncation property).
pub const INTERRUPT_ENV: &str = "GEARSWEEP_TEST_INTERRUPT_AFTER";

/// After this many checkpoints of `[continue]` jobs' branches are written the run
/// behaves as if SIGINT arrived (a branch interrupted part way, for its resume).
pub const INTERRUPT_POINTS_ENV: &str = "GEARSWEEP_TEST_INTERRUPT_AFTER_POINTS";

/// `run --shard K/N` of this K fails at once (the Slurm failure path).
pub const FAIL_SHARD_ENV: &str = "GEARSWEEP_TEST_FAIL_SHARD";

fn number(var: &str) -> Option<u64> {
    std::env::var(var).ok().and_then(|v| v.trim().parse().ok())
}

/// The job id of [`PANIC_ENV`].
pub fn panic_job() -> Option<u64> {
    number(PANIC_ENV)
}

/// Panics if `id` is the job of [`PANIC_ENV`] (`panic_job` read once per run).
pub fn maybe_panic(panic_job: Option<u64>, id: u64) {
    if panic_job == Some(id) {
        panic!("test panic requested by {PANIC_ENV} for job {id}");
    }
}

/// The job count of [`INTERRUPT_ENV`].
pub fn interrupt_after() -> Option<u64> {
    number(INTERRUPT_ENV)
}

/// The checkpoint count of [`INTERRUPT_POINTS_ENV`].
pub fn interrupt_after_points() -> Option<u64> {
    number(INTERRUPT_POINTS_ENV)
}

/// Whether shard `k` is the one [`FAIL_SHARD_ENV`] fails.
pub fn fails_shard(k: u64) -> bool {
    number(FAIL_SHARD_ENV) == Some(k)
}
