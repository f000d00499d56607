//! Lanes: `L` jobs of one [`LaneSystem`] advanced together, one per SIMD lane.
//!
//! A job's pipeline (`job::run_job_with`, or any loop of [`super::Rk4::period_with`]) is
//! one `async` function: every RK4 step goes through a [`StepEngine`]. On the lane engine
//! the batch owns the running job's numbers. At a period's start the job's constants and
//! its half-step terms are written into its lane of the batch's columns if they changed
//! (a stamp says: the gear's time terms once per period, its phase terms once per table
//! change), and its state and tangent vectors; a step is then a request, and the job
//! waits. The batch driver [`drive`] polls the jobs of its lanes until each waits on a
//! step, and [`Kernel::run`] takes the waiting steps at once with the same generic code
//! the scalar step runs ([`rk4_step`], [`LaneSystem::eval_terms`], [`rk4_tangent`]),
//! reading and writing the columns in place. Each job reads back its end state (its
//! observers see every step) and its tangent vectors only where an observer asks for
//! them ([`super::observer::Observer::wants_tangents`]) and at the period's end. Each
//! job's observers, tables, rounds and statuses are its own scalar code, untouched.
//!
//! Every lane computes exactly the operations of its job's scalar step (see
//! `model::scalar`), so a job's results do not depend on the width, on which jobs share
//! its batch, or on whether it ran in lanes at all.
//!
//! Dispatch: one binary; [`Lanes::kernel`] picks the instruction set at run time
//! (`is_x86_feature_detected!`): kernels compiled for AVX-512F and AVX2, and otherwise
//! the baseline target (SSE2 on x86_64, NEON on aarch64), each at width 2, 4 or 8.
//!
//! One file on purpose: the batch's column layout (`Soa`), the engine that fills it, the
//! kernels that read it and the driver are one unit whose private layout nothing else
//! may see.

// Lane and state loops index several arrays in step; index loops say so plainly.
#![allow(clippy::needless_range_loop)]

use super::rk4::{rk4_step, scalar_step, Rk4Stages, StepEngine, StepResult, STAGE_HALF_STEP};
use super::tangent::rk4_tangent;
use super::{LaneSystem, StopReason};
use crate::model::scalar::{Dual, F64x, Real};
use crate::model::{State, N_STATE};
use std::cell::{Cell, RefCell};
use std::ops::ControlFlow;

/// Where a lane's step stands.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
enum Phase {
    /// no step asked
    #[default]
    Idle,
    /// a step is asked and not yet taken
    Asked,
    /// the kernel took it: `Ok`, or the stop
    Done(Option<StopReason>),
    /// the kernel could not take it (it panicked): the job takes it scalar
    Retry,
}

/// The batch's columns, one per lane: where a running job's numbers live. A step reads
/// and writes only the columns.
struct Soa<S: LaneSystem, const L: usize> {
    /// the jobs' constants (`None` until a job begins; unused lanes hold the first job's)
    consts: Option<S::Consts<F64x<L>>>,
    h: F64x<L>,
    bound: F64x<L>,
    /// each lane's terms on its half-step grid (rows past a lane's 2·N_s + 1 are not its)
    terms: Vec<S::Terms<F64x<L>>>,
    /// the state: the start of the next step, the end state after it
    s: [F64x<L>; N_STATE],
    /// the first stage's evaluation of the last step
    e0: Option<S::Learned<F64x<L>>>,
    /// tangent vectors (rows beyond a lane's count are not its)
    tangents: Vec<[F64x<L>; N_STATE]>,
    /// tangent vectors per lane
    k: [usize; L],
    /// the step index each lane asks
    step: [usize; L],
    ask: [Phase; L],
    /// the kernel's stage states, kept so no step clears them
    stages: Rk4Stages<F64x<L>>,
}

impl<S: LaneSystem, const L: usize> Default for Soa<S, L> {
    fn default() -> Self {
        let z = F64x::splat(0.0);
        Soa {
            consts: None,
            h: z,
            bound: F64x::splat(1.0),
            terms: Vec::new(),
            s: [z; N_STATE],
            e0: None,
            tangents: Vec::new(),
            k: [0; L],
            step: [0; L],
            ask: [Phase::Idle; L],
            stages: Rk4Stages { x: [[z; N_STATE]; 4], next: [z; N_STATE] },
        }
    }
}

/// The `L` lanes of one batch driver (one thread owns it and every job in it).
pub struct Batch<S: LaneSystem, const L: usize> {
    soa: RefCell<Soa<S, L>>,
}

impl<S: LaneSystem, const L: usize> Default for Batch<S, L> {
    fn default() -> Self {
        Batch { soa: RefCell::new(Soa::default()) }
    }
}

impl<S: LaneSystem, const L: usize> Batch<S, L> {
    /// Lane l has a step asked and not yet taken.
    pub fn asked(&self, l: usize) -> bool {
        self.soa.borrow().ask[l] == Phase::Asked
    }
    /// Forgets lane l's step (its job is gone: it panicked).
    pub fn reset(&self, l: usize) {
        self.soa.borrow_mut().ask[l] = Phase::Idle;
    }
}

/// The engine of one job in lane `lane` of a batch: its numbers live in the lane's
/// column from its period's start to its end, and each step is asked of the batch and
/// awaited. Made per job.
pub struct LaneEngine<'a, S: LaneSystem, const L: usize> {
    batch: &'a Batch<S, L>,
    lane: usize,
    /// the stamp of the constants and terms in the column (`None`: none yet)
    stamp: Cell<Option<(u64, u64)>>,
    /// the job's tangent vectors equal the column's
    synced: Cell<bool>,
}

impl<'a, S: LaneSystem, const L: usize> LaneEngine<'a, S, L> {
    /// The engine of a new job in lane `lane` of `batch`.
    pub fn new(batch: &'a Batch<S, L>, lane: usize) -> Self {
        assert!(lane < L, "at most {L} lanes");
        LaneEngine { batch, lane, stamp: Cell::new(None), synced: Cell::new(true) }
    }

    /// The column's tangent vectors into `tangents`.
    fn take_tangents(&self, b: &Soa<S, L>, tangents: &mut [State]) {
        let l = self.lane;
        for (v, t) in tangents.iter_mut().enumerate() {
            for j in 0..N_STATE {
                t[j] = b.tangents[v][j].0[l];
            }
        }
        self.synced.set(true);
    }

    /// `tangents` into the column.
    fn give_tangents(&self, b: &mut Soa<S, L>, tangents: &[State]) {
        let l = self.lane;
        while b.tangents.len() < tangents.len() {
            b.tangents.push([F64x::splat(0.0); N_STATE]);
        }
        for (v, t) in tangents.iter().enumerate() {
            for j in 0..N_STATE {
                b.tangents[v][j].0[l] = t[j];
            }
        }
        b.k[l] = tangents.len();
        self.synced.set(true);
    }
}

/// Waits once: pending on its first poll, ready on the next (the driver polls a lane
/// again only after the kernel answered it).
struct Yield(bool);

impl std::future::Future for Yield {
    type Output = ();
    fn poll(mut self: std::pin::Pin<&mut Self>, _: &mut std::task::Context<'_>) -> std::task::Poll<()> {
        if self.0 {
            std::task::Poll::Ready(())
        } else {
            self.0 = true;
            std::task::Poll::Pending
        }
    }
}

impl<S: LaneSystem, const L: usize> StepEngine<S> for LaneEngine<'_, S, L> {
    fn begin(&self, sys: &S, s: &State, tangents: &[State]) {
        let l = self.lane;
        let mut b = self.batch.soa.borrow_mut();
        let stamp = sys.stamp();
        if stamp.is_none() || self.stamp.get() != stamp {
            let c = sys.consts();
            S::set_consts(b.consts.get_or_insert_with(|| S::splat_consts(&c)), l, &c);
            b.h.0[l] = sys.h();
            b.bound.0[l] = sys.bound();
            let n = sys.half_steps();
            for i in 0..n {
                let t = sys.terms(i);
                if i == b.terms.len() {
                    b.terms.push(S::splat_terms(&t));
                }
                S::set_terms(&mut b.terms[i], l, &t);
            }
            self.stamp.set(stamp);
        }
        for j in 0..N_STATE {
            b.s[j].0[l] = s[j];
        }
        self.give_tangents(&mut b, tangents);
    }

    async fn step(&self, sys: &S, k: usize, s: &State, tangents: &mut [State], lend: bool) -> StepResult<S::Eval> {
        let l = self.lane;
        {
            let mut b = self.batch.soa.borrow_mut();
            b.step[l] = k;
            b.ask[l] = Phase::Asked;
        }
        loop {
            Yield(false).await;
            let mut b = self.batch.soa.borrow_mut();
            match b.ask[l] {
                Phase::Done(stop) => {
                    b.ask[l] = Phase::Idle;
                    if let Some(r) = stop {
                        // the column holds the state and tangents before the step
                        self.take_tangents(&b, tangents);
                        return Err(r);
                    }
                    let mut next = [0.0; N_STATE];
                    for j in 0..N_STATE {
                        next[j] = b.s[j].0[l];
                    }
                    if lend {
                        self.take_tangents(&b, tangents);
                    } else {
                        self.synced.set(tangents.is_empty());
                    }
                    let e = S::learned_lane(b.e0.as_ref().expect("the kernel ran"), l);
                    return Ok((next, e));
                }
                Phase::Retry => {
                    b.ask[l] = Phase::Idle;
                    if !self.synced.get() {
                        self.take_tangents(&b, tangents);
                    }
                    let r = scalar_step(sys, k, s, tangents);
                    if let Ok((next, _)) = &r {
                        for j in 0..N_STATE {
                            b.s[j].0[l] = next[j];
                        }
                        self.give_tangents(&mut b, tangents);
                    }
                    return r;
                }
                // polled before the kernel ran: still asked
                Phase::Asked | Phase::Idle => {}
            }
        }
    }

    fn put_tangents(&self, tangents: &[State]) {
        self.give_tangents(&mut self.batch.soa.borrow_mut(), tangents);
    }

    fn end(&self, tangents: &mut [State]) {
        if !self.synced.get() {
            self.take_tangents(&self.batch.soa.borrow(), tangents);
        }
    }
}

/// The instruction set a kernel is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512F (8 f64 per vector)
    Avx512,
    /// AVX2 (4 f64 per vector)
    Avx2,
    /// the baseline target: SSE2 on x86_64, NEON on aarch64 (2 f64 per vector)
    Baseline,
}

impl Isa {
    /// This CPU runs it.
    pub fn available(self) -> bool {
        match self {
            Isa::Avx512 => has_avx512(),
            Isa::Avx2 => has_avx2(),
            Isa::Baseline => true,
        }
    }
}

/// The batch step: an instruction set and a width (jobs per batch: 2, 4 or 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kernel {
    isa: Isa,
    width: usize,
}

/// What `--lanes` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lanes {
    /// the widest kernel this CPU runs
    Auto,
    /// that many jobs per batch (1 = the scalar path, no batching)
    Fixed(usize),
}

impl Lanes {
    /// The widths `--lanes` accepts.
    pub const ALLOWED: &'static str = "auto, 1, 2, 4 or 8";

    /// Parses `auto`, 1, 2, 4 or 8.
    pub fn parse(s: &str) -> Result<Lanes, String> {
        match s {
            "auto" => Ok(Lanes::Auto),
            "1" | "2" | "4" | "8" => Ok(Lanes::Fixed(s.parse().expect("a digit"))),
            _ => Err(format!("--lanes {s:?}: must be {}", Self::ALLOWED)),
        }
    }

    /// The kernel these lanes run on this CPU (`None`: the scalar path).
    pub fn kernel(self) -> Option<Kernel> {
        let k = |isa, width| Some(Kernel { isa, width });
        match self {
            Lanes::Fixed(1) => None,
            Lanes::Fixed(8) if has_avx512() => k(Isa::Avx512, 8),
            Lanes::Fixed(n @ (4 | 8)) if has_avx2() => k(Isa::Avx2, n),
            Lanes::Fixed(n) => k(Isa::Baseline, n),
            Lanes::Auto if has_avx512() => k(Isa::Avx512, 8),
            // 8 lanes of AVX2 (two vectors per operation, more independent work to hide
            // division and square-root latency) beat 4: the quickstart on one thread of
            // an AMD EPYC (Zen 3) in 57.7 s against 64.0 s (PERFORMANCE.md)
            Lanes::Auto if has_avx2() => k(Isa::Avx2, 8),
            Lanes::Auto => k(Isa::Baseline, 2),
        }
    }

    /// The kernel a run of `jobs` independent jobs (or chains) on `threads` threads takes:
    /// [`Lanes::kernel`], narrowed so that no thread's batch has more lanes than it has
    /// jobs ([`Kernel::fit`]); one job per thread runs scalar.
    pub fn kernel_for(self, jobs: u64, threads: usize) -> Option<Kernel> {
        self.kernel().and_then(|k| k.fit(jobs.div_ceil(threads.max(1) as u64)))
    }

    /// How these lanes run here, for `plan` and the run's report.
    pub fn describe(self) -> String {
        describe(self.kernel())
    }
}

/// How a kernel (`None`: the scalar path) runs, for `plan` and `single`.
pub fn describe(k: Option<Kernel>) -> String {
    match k {
        None => "1 (scalar)".into(),
        Some(k) => format!("{} ({})", k.width(), k.isa()),
    }
}

#[cfg(target_arch = "x86_64")]
fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
}
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}
#[cfg(not(target_arch = "x86_64"))]
fn has_avx512() -> bool {
    false
}
#[cfg(not(target_arch = "x86_64"))]
fn has_avx2() -> bool {
    false
}

impl Kernel {
    /// `width` lanes of `isa`, if this CPU runs it and the width is 2, 4 or 8.
    pub fn new(isa: Isa, width: usize) -> Option<Kernel> {
        (isa.available() && matches!(width, 2 | 4 | 8)).then_some(Kernel { isa, width })
    }

    /// `width` lanes on the baseline target (any CPU).
    pub fn baseline(width: usize) -> Kernel {
        Kernel::new(Isa::Baseline, width).expect("width 2, 4 or 8")
    }

    /// Jobs per batch.
    pub fn width(self) -> usize {
        self.width
    }

    /// The instruction set, as a name.
    pub fn isa(self) -> &'static str {
        match self.isa {
            Isa::Avx512 => "AVX-512F",
            Isa::Avx2 => "AVX2",
            Isa::Baseline if cfg!(target_arch = "aarch64") => "NEON",
            Isa::Baseline => "SSE2",
        }
    }

    /// This kernel for `jobs` jobs at once: the narrowest width (2, 4, 8, at most this
    /// one's) that holds them all, so no lane computes for nothing; `None` (the scalar
    /// path) for one job. A narrower width of AVX-512F or AVX2 runs AVX2 (vectors no wider
    /// than the lanes), the baseline stays the baseline.
    pub fn fit(self, jobs: u64) -> Option<Kernel> {
        let width = [2, 4, 8].into_iter().find(|&w| w as u64 >= jobs).unwrap_or(8).min(self.width);
        if jobs <= 1 {
            return None;
        }
        if width == self.width {
            return Some(self);
        }
        let isa = match self.isa {
            Isa::Avx512 | Isa::Avx2 => Isa::Avx2,
            Isa::Baseline => Isa::Baseline,
        };
        Kernel::new(isa, width)
    }

    /// Takes the asked steps of `batch` at once ([`batch_body`]). A panic inside the
    /// kernel leaves every asked step to be taken scalar by its job.
    pub fn run<S: LaneSystem, const L: usize>(self, batch: &Batch<S, L>) {
        debug_assert_eq!(L, self.width, "a batch of the kernel's width");
        let mut b = batch.soa.borrow_mut();
        if !b.ask.contains(&Phase::Asked) {
            return;
        }
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a Kernel of this ISA is made only where `is_x86_feature_detected!` holds.
            Isa::Avx512 => unsafe { batch_avx512(&mut b) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Isa::Avx2 => unsafe { batch_avx2(&mut b) },
            _ => batch_baseline(&mut b),
        }));
        if r.is_err() {
            for ph in b.ask.iter_mut() {
                if *ph == Phase::Asked {
                    *ph = Phase::Retry;
                }
            }
        }
    }
}

/// The body of a batch step in `L` lanes (the `L` in scope where it expands), expanded
/// inside each kernel function so that every closure in it is compiled for that
/// kernel's instruction set.
///
/// The lanes of a batch step in phase: the kernel takes the latest step index asked, for
/// every lane that asks it, and the others wait. A job that starts in a lane asks step 0
/// while the others are mid-period, and joins them when their periods end (a wait of
/// less than one period per job). So every stage term is one row of the column tables.
/// Lanes without a step compute whatever their columns hold; nothing of theirs is
/// written.
// `!(|x| <= bound)` is true for NaN too: a NaN state diverged.
macro_rules! batch_body {
    ($b:expr) => {{
        let b: &mut Soa<S, L> = $b;
        let mut kk = 0;
        for l in 0..L {
            if b.ask[l] == Phase::Asked {
                kk = kk.max(b.step[l]);
            }
        }
        let mut sel = [false; L];
        for l in 0..L {
            sel[l] = b.ask[l] == Phase::Asked && b.step[l] == kk;
        }
        let i = 2 * kk;
        let mut stages = BatchStages::<S, L> {
            c: b.consts.as_ref().expect("a lane began"),
            t: [&b.terms[i], &b.terms[i + 1], &b.terms[i + 2]],
            k: kk,
            e0: None,
            stop: [false; L],
        };
        let h = b.h;
        let out = &mut b.stages;
        rk4_step(&b.s, h, out, |c, x, dx| stages.eval(c, x, dx));
        let mut ok = sel;
        let mut stop = [None; L];
        for l in 0..L {
            if stages.stop[l] {
                stop[l] = Some(S::STOP);
            }
        }
        for x in out.next.iter() {
            let m = x.abs().le(b.bound);
            for l in 0..L {
                if !m[l] && stop[l].is_none() {
                    stop[l] = Some(StopReason::Diverged);
                }
            }
        }
        for l in 0..L {
            ok[l] &= stop[l].is_none();
        }
        let mut mask = [0u64; L];
        for l in 0..L {
            mask[l] = (ok[l] as u64).wrapping_neg();
        }
        // opaque, so the blends stay bit operations and not masked stores
        let mask = std::hint::black_box(mask);
        let kmax = (0..L).filter(|&l| sel[l]).map(|l| b.k[l]).max().unwrap_or(0);
        for v in 0..kmax {
            let mut w = b.tangents[v];
            rk4_tangent(&mut w, h, |c, dv| stages.jvp(c, &out.x[c], dv));
            crate::each_state!(j => {
                b.tangents[v][j] = blend(&mask, w[j], b.tangents[v][j]);
            });
        }
        crate::each_state!(j => {
            b.s[j] = blend(&mask, out.next[j], b.s[j]);
        });
        b.e0 = stages.e0;
        for l in 0..L {
            if sel[l] {
                b.ask[l] = Phase::Done(stop[l]);
            }
        }
    }};
}

/// `a` where `mask` is all ones, else `b`, by bits: a blend and a whole store (a select
/// here compiled to masked stores, `vmaskmovpd`, which are microcoded on AMD's cores).
#[inline(always)]
fn blend<const L: usize>(mask: &[u64; L], a: F64x<L>, b: F64x<L>) -> F64x<L> {
    let mut r = [0.0; L];
    for l in 0..L {
        r[l] = f64::from_bits((a.0[l].to_bits() & mask[l]) | (b.0[l].to_bits() & !mask[l]));
    }
    F64x(r)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn batch_avx512<S: LaneSystem, const L: usize>(b: &mut Soa<S, L>) {
    batch_body!(b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn batch_avx2<S: LaneSystem, const L: usize>(b: &mut Soa<S, L>) {
    batch_body!(b)
}

/// The batch step in `L` lanes on the baseline target.
fn batch_baseline<S: LaneSystem, const L: usize>(b: &mut Soa<S, L>) {
    batch_body!(b)
}

/// The stage evaluations of a batch step: the same right-hand side for every lane,
/// with the stop test of each stage kept per lane.
struct BatchStages<'a, S: LaneSystem, const L: usize> {
    c: &'a S::Consts<F64x<L>>,
    t: [&'a S::Terms<F64x<L>>; 3],
    k: usize,
    e0: Option<S::Learned<F64x<L>>>,
    stop: [bool; L],
}

impl<S: LaneSystem, const L: usize> BatchStages<'_, S, L> {
    #[inline(always)]
    fn eval(&mut self, c: usize, x: &[F64x<L>; N_STATE], dx: &mut [F64x<L>; N_STATE]) -> ControlFlow<()> {
        let e = S::eval_terms(self.c, self.t[STAGE_HALF_STEP[c]], self.k, x, dx);
        if c == 0 {
            self.e0 = Some(e);
        }
        let hit: [bool; L] = S::stops(&e);
        for i in 0..L {
            self.stop[i] |= hit[i];
        }
        ControlFlow::Continue(())
    }

    /// J·v at stage c, the stage state `x`, as the dual evaluation of the same code.
    #[inline(always)]
    fn jvp(&self, c: usize, x: &[F64x<L>; N_STATE], v: &[F64x<L>; N_STATE]) -> [F64x<L>; N_STATE] {
        let zero = F64x::splat(0.0);
        let mut sd = [Dual::new(zero, zero); N_STATE];
        crate::each_state!(j => {
            sd[j] = Dual::new(x[j], v[j]);
        });
        let mut od = sd;
        S::eval_terms(self.c, self.t[STAGE_HALF_STEP[c]], self.k, &sd, &mut od);
        let mut r = [zero; N_STATE];
        crate::each_state!(j => {
            r[j] = od[j].du;
        });
        r
    }
}

/// A lane's work: a future that runs jobs on a [`LaneEngine`] of its slot.
pub type LaneTask<'t> = std::pin::Pin<Box<dyn std::future::Future<Output = ()> + 't>>;

/// What to do after a lane's task panicked: go on with another task in that lane (or
/// none), or stop the whole batch.
pub type AfterPanic<'t> = ControlFlow<(), Option<LaneTask<'t>>>;

/// The batch driver: keeps a task in every lane of `batch` while `refill(lane)` gives
/// one, polls each task until it waits on a step or ends, takes the asked steps in one
/// [`Kernel::run`], and repeats until no lane has a task. A task that panics is dropped
/// (its step forgotten) and `on_panic(lane, payload)` says what follows; the other
/// lanes' tasks are untouched.
pub fn drive<'t, S: LaneSystem, const L: usize>(
    kernel: Kernel,
    batch: &Batch<S, L>,
    mut refill: impl FnMut(usize) -> Option<LaneTask<'t>>,
    mut on_panic: impl FnMut(usize, Box<dyn std::any::Any + Send>) -> AfterPanic<'t>,
) {
    let mut tasks: Vec<Option<LaneTask<'t>>> = (0..L).map(|_| None).collect();
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    loop {
        for (l, t) in tasks.iter_mut().enumerate() {
            if t.is_none() {
                *t = refill(l);
            }
        }
        if tasks.iter().all(Option::is_none) {
            return;
        }
        for (l, t) in tasks.iter_mut().enumerate() {
            let Some(fut) = t.as_mut() else { continue };
            if batch.asked(l) {
                continue;
            }
            match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| fut.as_mut().poll(&mut cx))) {
                Ok(std::task::Poll::Pending) => {}
                Ok(std::task::Poll::Ready(())) => *t = None,
                Err(e) => {
                    batch.reset(l);
                    *t = None;
                    match on_panic(l, e) {
                        ControlFlow::Continue(next) => *t = next,
                        ControlFlow::Break(()) => return,
                    }
                }
            }
        }
        kernel.run(batch);
    }
}

/// Runs `n` integrations of any [`LaneSystem`] in one batch of `L` lanes of `kernel` on
/// this thread, job i given its lane's engine (a future such as a loop of
/// [`super::Rk4::period_with`]); their outputs in order. A panic in a job is re-raised.
/// For the oracle tests and the benchmarks.
pub fn run_batch<'b, S: LaneSystem, const L: usize, T>(
    kernel: Kernel,
    batch: &'b Batch<S, L>,
    n: usize,
    job: impl Fn(usize, LaneEngine<'b, S, L>) -> std::pin::Pin<Box<dyn std::future::Future<Output = T> + 'b>>,
) -> Vec<T> {
    let out: std::cell::RefCell<Vec<Option<T>>> = std::cell::RefCell::new((0..n).map(|_| None).collect());
    let mut next = 0;
    let out_ref = &out;
    drive(
        kernel,
        batch,
        |l| {
            (next < n).then(|| {
                let i = next;
                next += 1;
                let fut = job(i, LaneEngine::new(batch, l));
                Box::pin(async move {
                    let r = fut.await;
                    out_ref.borrow_mut()[i] = Some(r);
                }) as LaneTask<'_>
            })
        },
        |_, e| std::panic::resume_unwind(e),
    );
    out.into_inner().into_iter().map(|r| r.expect("every job ran")).collect()
}
