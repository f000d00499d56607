//! Lanes: `L` gear jobs advanced together, one per SIMD lane (issue 14).
//!
//! A job's pipeline (`job::run_job_with`) is one `async` function: every RK4 step goes
//! through a [`StepEngine`]. On the lane engine a step is a request: the job writes its
//! coefficients (once per job), stage terms, λ, h, state and tangent vectors into its
//! column of a [`Batch`] (structure of arrays, so the kernel loads whole vectors) and
//! waits. The batch driver [`drive`] polls the jobs of its lanes until each waits on a
//! step, and [`Kernel::run`] takes all the waiting steps at once with the same generic
//! code the scalar step runs ([`rk4_step`], [`rhs_core`], [`rk4_tangent`]); each job
//! then reads its column of the results. Each job's
//! observers, tables, rounds and statuses are its own scalar code, untouched.
//!
//! Every lane computes exactly the operations of its job's scalar step (see
//! `model::scalar`), so a job's results do not depend on the width, on which jobs share
//! its batch, or on whether it ran in lanes at all.
//!
//! Dispatch: one binary; [`Kernel::new`] picks the instruction set at run time
//! (`is_x86_feature_detected!`): the 8-lane kernel compiled for AVX-512F, the 4-lane one
//! for AVX2, and otherwise the baseline target (SSE2 on x86_64, NEON on aarch64), which
//! runs any width with 2-wide vectors.
//!
//! One file on purpose: the batch's column layout (`Soa`, spelled once by `soa_columns!`),
//! the engine that fills it, the kernels that read it and the driver are one unit whose
//! private layout nothing else may see; split, the layout would have to become an
//! interface. (Issue 26 moves the running jobs' numbers into the batch and will revisit
//! this.)

// Lane and state loops index several arrays in step; index loops say so plainly.
#![allow(clippy::needless_range_loop)]

use super::rk4::{rk4_step, scalar_step, Rk4Stages, StepEngine, StepResult, STAGE_HALF_STEP};
use super::tangent::rk4_tangent;
use super::{GearSystem, StopReason, System};
use crate::model::rhs::{rhs_core, MeshEval, PhaseTerms, RhsCoeffs, TimeTerms};
use crate::model::scalar::{Dual, F64x, Real};
use crate::model::{State, N_STATE};
use std::cell::{Cell, RefCell};
use std::ops::ControlFlow;

/// Columns of the batch buffer: the widest kernel's lanes.
const W: usize = 8;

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

/// The batch buffer: every per-job input and output of a step, one column per lane.
#[derive(Debug, Clone)]
struct Soa {
    rc: RhsCoeffs<F64x<W>>,
    tt: [TimeTerms<F64x<W>>; 3],
    pt: [PhaseTerms<F64x<W>>; 3],
    lambda: F64x<W>,
    h: F64x<W>,
    bound: F64x<W>,
    /// the state in, the end state out
    s: [F64x<W>; N_STATE],
    /// the first stage's evaluation out
    e0: MeshEval<F64x<W>>,
    /// tangent vectors in and out (rows beyond a lane's count are not its)
    tangents: Vec<[F64x<W>; N_STATE]>,
    /// tangent vectors per lane
    k: [usize; W],
    phase: [Phase; W],
}

/// `L` lanes of a batch column row.
#[inline(always)]
fn narrow<const L: usize>(x: &F64x<W>) -> F64x<L> {
    let mut r = [0.0; L];
    r.copy_from_slice(&x.0[..L]);
    F64x(r)
}

/// Writes `L` lanes into a batch row.
#[inline(always)]
fn widen<const L: usize>(dst: &mut F64x<W>, x: &F64x<L>) {
    dst.0[..L].copy_from_slice(&x.0);
}

macro_rules! soa_columns {
    ($name:ident { $($f:ident),* }) => {
        impl $name<F64x<W>> {
            /// Writes one job's values into column l.
            #[inline(always)]
            fn set_lane(&mut self, l: usize, v: &$name) {
                $(self.$f.0[l] = v.$f;)*
            }
            /// The first `L` lanes.
            #[inline(always)]
            fn narrow<const L: usize>(&self) -> $name<F64x<L>> {
                $name { $($f: narrow(&self.$f)),* }
            }
        }
    };
}
soa_columns!(TimeTerms { kh, drive, unb_px, unb_py, unb_gx, unb_gy, z });
soa_columns!(PhaseTerms { lever, wear, compliance });
soa_columns!(RhsCoeffs {
    b0,
    zeta_h,
    mu,
    k_i,
    clearance_ratio,
    inv_m1,
    inv_mp,
    inv_m2,
    inv_mg,
    two_z1,
    two_z2,
    two_zp,
    two_zg,
    vel1,
    vel2,
    film1,
    film2,
    w1,
    wp,
    w2,
    wg
});

impl Default for Soa {
    fn default() -> Self {
        let z = F64x::splat(0.0);
        // column values for lanes no job has used yet: a harmless finite model
        let one = F64x::splat(1.0);
        let tt = TimeTerms { kh: one, drive: z, unb_px: z, unb_py: z, unb_gx: z, unb_gy: z, z };
        let pt = PhaseTerms { lever: z, wear: z, compliance: z };
        Soa {
            rc: RhsCoeffs {
                b0: one,
                zeta_h: z,
                mu: z,
                k_i: one,
                clearance_ratio: z,
                inv_m1: one,
                inv_mp: one,
                inv_m2: one,
                inv_mg: one,
                two_z1: z,
                two_z2: z,
                two_zp: z,
                two_zg: z,
                vel1: z,
                vel2: z,
                film1: z,
                film2: z,
                w1: z,
                wp: z,
                w2: z,
                wg: z,
            },
            tt: [tt; 3],
            pt: [pt; 3],
            lambda: one,
            h: z,
            bound: one,
            s: [z; N_STATE],
            e0: MeshEval { mesh_force: z, contact_force: z, ecc2: z },
            tangents: Vec::new(),
            k: [0; W],
            phase: [Phase::Idle; W],
        }
    }
}

/// The lanes of one batch driver (one thread owns it and every job in it).
#[derive(Debug, Default)]
pub struct Batch {
    soa: RefCell<Soa>,
}

impl Batch {
    /// Lane l has a step asked and not yet taken.
    pub fn asked(&self, l: usize) -> bool {
        self.soa.borrow().phase[l] == Phase::Asked
    }
    /// Forgets lane l's step (its job is gone: it panicked).
    pub fn reset(&self, l: usize) {
        self.soa.borrow_mut().phase[l] = Phase::Idle;
    }
}

/// The engine of one job in lane `lane` of a batch: each step is asked of the batch and
/// awaited. Made per job, so the job's coefficients are written once, at its first step.
#[derive(Debug)]
pub struct LaneEngine<'a> {
    batch: &'a Batch,
    lane: usize,
    fresh: Cell<bool>,
}

impl<'a> LaneEngine<'a> {
    /// The engine of a new job in lane `lane` of `batch`.
    pub fn new(batch: &'a Batch, lane: usize) -> Self {
        assert!(lane < W, "at most {W} lanes");
        LaneEngine { batch, lane, fresh: Cell::new(true) }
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

impl StepEngine<GearSystem> for LaneEngine<'_> {
    async fn step(&self, sys: &GearSystem, k: usize, s: &State, tangents: &mut [State]) -> StepResult<MeshEval> {
        let l = self.lane;
        {
            let mut b = self.batch.soa.borrow_mut();
            if self.fresh.replace(false) {
                b.rc.set_lane(l, &sys.model().rc);
            }
            let i = 2 * k;
            for c in 0..3 {
                let (tt, pt, _) = sys.stage(k, i + c);
                b.tt[c].set_lane(l, tt);
                b.pt[c].set_lane(l, pt);
            }
            b.lambda.0[l] = sys.stage(k, i).2;
            b.h.0[l] = sys.h();
            b.bound.0[l] = sys.bound();
            for j in 0..N_STATE {
                b.s[j].0[l] = s[j];
            }
            while b.tangents.len() < tangents.len() {
                b.tangents.push([F64x::splat(0.0); N_STATE]);
            }
            for (v, t) in tangents.iter().enumerate() {
                for j in 0..N_STATE {
                    b.tangents[v][j].0[l] = t[j];
                }
            }
            b.k[l] = tangents.len();
            b.phase[l] = Phase::Asked;
        }
        loop {
            Yield(false).await;
            let mut b = self.batch.soa.borrow_mut();
            match b.phase[l] {
                Phase::Done(stop) => {
                    b.phase[l] = Phase::Idle;
                    if let Some(r) = stop {
                        return Err(r);
                    }
                    let mut next = [0.0; N_STATE];
                    for j in 0..N_STATE {
                        next[j] = b.s[j].0[l];
                    }
                    for (v, t) in tangents.iter_mut().enumerate() {
                        for j in 0..N_STATE {
                            t[j] = b.tangents[v][j].0[l];
                        }
                    }
                    let e = &b.e0;
                    return Ok((
                        next,
                        MeshEval { mesh_force: e.mesh_force.0[l], contact_force: e.contact_force.0[l], ecc2: e.ecc2.0[l] },
                    ));
                }
                Phase::Retry => {
                    b.phase[l] = Phase::Idle;
                    drop(b);
                    return scalar_step(sys, k, s, tangents);
                }
                // polled before the kernel ran: still asked
                Phase::Asked | Phase::Idle => {}
            }
        }
    }
}

/// The batch step of one instruction set and width.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// 8 lanes, AVX-512F
    Avx512x8,
    /// 4 lanes, AVX2
    Avx2x4,
    /// any width on the baseline target (SSE2 / NEON: 2-wide vectors)
    Baseline(usize),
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
        match self {
            Lanes::Fixed(1) => None,
            Lanes::Fixed(8) if has_avx512() => Some(Kernel::Avx512x8),
            Lanes::Fixed(4) if has_avx2() => Some(Kernel::Avx2x4),
            Lanes::Fixed(n) => Some(Kernel::Baseline(n)),
            Lanes::Auto if has_avx512() => Some(Kernel::Avx512x8),
            Lanes::Auto if has_avx2() => Some(Kernel::Avx2x4),
            Lanes::Auto => Some(Kernel::Baseline(2)),
        }
    }

    /// How these lanes run here, for `plan` and the run's report.
    pub fn describe(self) -> String {
        match self.kernel() {
            None => "1 (scalar)".into(),
            Some(k) => format!("{} ({})", k.width(), k.isa()),
        }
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
    /// Jobs per batch.
    pub fn width(self) -> usize {
        match self {
            Kernel::Avx512x8 => 8,
            Kernel::Avx2x4 => 4,
            Kernel::Baseline(n) => n,
        }
    }

    /// The instruction set it is compiled for.
    pub fn isa(self) -> &'static str {
        match self {
            Kernel::Avx512x8 => "AVX-512F",
            Kernel::Avx2x4 => "AVX2",
            Kernel::Baseline(_) if cfg!(target_arch = "aarch64") => "NEON",
            Kernel::Baseline(_) => "SSE2",
        }
    }

    /// Takes the asked steps of the batch's first [`Kernel::width`] lanes at once; lanes
    /// without a step compute whatever their columns hold, and are ignored. A panic
    /// inside the kernel leaves every asked step to be taken scalar by its job.
    pub fn run(self, batch: &Batch) {
        let mut b = batch.soa.borrow_mut();
        if !b.phase[..self.width()].contains(&Phase::Asked) {
            return;
        }
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: chosen only where `is_x86_feature_detected!("avx512f")` holds.
            Kernel::Avx512x8 => unsafe { batch_avx512(&mut b) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: chosen only where `is_x86_feature_detected!("avx2")` holds.
            Kernel::Avx2x4 => unsafe { batch_avx2(&mut b) },
            Kernel::Baseline(2) => batch_baseline::<2>(&mut b),
            Kernel::Baseline(4) => batch_baseline::<4>(&mut b),
            _ => batch_baseline::<8>(&mut b),
        }));
        let answer = |ph: &mut Phase, to: Phase| {
            if *ph == Phase::Asked {
                *ph = to;
            }
        };
        if r.is_err() {
            for ph in b.phase.iter_mut() {
                answer(ph, Phase::Retry);
            }
        }
    }
}

/// The body of a batch step in `L` lanes (the `L` in scope where it expands), expanded
/// inside each kernel function so that every closure in it is compiled for that
/// kernel's instruction set.
// `!(|x| <= bound)` is true for NaN too: a NaN state diverged.
macro_rules! batch_body {
    ($b:expr) => {{
        let b: &mut Soa = $b;
        let rc = b.rc.narrow::<L>();
        let tt = [b.tt[0].narrow::<L>(), b.tt[1].narrow::<L>(), b.tt[2].narrow::<L>()];
        let pt = [b.pt[0].narrow::<L>(), b.pt[1].narrow::<L>(), b.pt[2].narrow::<L>()];
        let lambda = narrow::<L>(&b.lambda);
        let h = narrow::<L>(&b.h);
        let bounds = narrow::<L>(&b.bound);
        let zero = F64x::<L>::splat(0.0);
        let mut s = [zero; N_STATE];
        crate::each_state!(j => {
            s[j] = narrow(&b.s[j]);
        });
        let mut stages = BatchStages { rc: &rc, tt: &tt, pt: &pt, lambda, e0: MeshEval::zero_lanes(), contact: [false; L] };
        let mut out = Rk4Stages { x: [[zero; N_STATE]; 4], next: [zero; N_STATE] };
        rk4_step(&s, h, &mut out, |c, x, dx| stages.eval(c, x, dx));
        let mut stop = [None; L];
        for i in 0..L {
            if stages.contact[i] {
                stop[i] = Some(StopReason::BearingContact);
            }
        }
        for x in out.next.iter() {
            let m = x.abs().le(bounds);
            for i in 0..L {
                if !m[i] && stop[i].is_none() {
                    stop[i] = Some(StopReason::Diverged);
                }
            }
        }
        let kmax = (0..L).filter(|&i| b.phase[i] == Phase::Asked).map(|i| b.k[i]).max().unwrap_or(0);
        for v in 0..kmax {
            let mut w = [zero; N_STATE];
            crate::each_state!(j => {
                w[j] = narrow(&b.tangents[v][j]);
            });
            rk4_tangent(&mut w, h, |c, dv| stages.jvp(c, &out.x[c], dv));
            crate::each_state!(j => {
                widen(&mut b.tangents[v][j], &w[j]);
            });
        }
        crate::each_state!(j => {
            widen(&mut b.s[j], &out.next[j]);
        });
        widen(&mut b.e0.mesh_force, &stages.e0.mesh_force);
        widen(&mut b.e0.contact_force, &stages.e0.contact_force);
        widen(&mut b.e0.ecc2, &stages.e0.ecc2);
        for i in 0..L {
            if b.phase[i] == Phase::Asked {
                b.phase[i] = Phase::Done(stop[i]);
            }
        }
    }};
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn batch_avx512(b: &mut Soa) {
    const L: usize = 8;
    batch_body!(b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn batch_avx2(b: &mut Soa) {
    const L: usize = 4;
    batch_body!(b)
}

/// The batch step in `L` lanes on the baseline target.
fn batch_baseline<const L: usize>(b: &mut Soa) {
    batch_body!(b)
}

/// The stage evaluations of a batch step: the same right-hand side for every lane,
/// with the contact test of each stage kept per lane.
struct BatchStages<'a, const L: usize> {
    rc: &'a RhsCoeffs<F64x<L>>,
    tt: &'a [TimeTerms<F64x<L>>; 3],
    pt: &'a [PhaseTerms<F64x<L>>; 3],
    lambda: F64x<L>,
    e0: MeshEval<F64x<L>>,
    contact: [bool; L],
}

impl<const L: usize> BatchStages<'_, L> {
    #[inline(always)]
    fn eval(&mut self, c: usize, x: &[F64x<L>; N_STATE], dx: &mut [F64x<L>; N_STATE]) -> ControlFlow<()> {
        let st = STAGE_HALF_STEP[c];
        let e = rhs_core(self.rc, &self.tt[st], &self.pt[st], self.lambda, x, dx);
        if c == 0 {
            self.e0 = e;
        }
        let hit = e.ecc2.ge(F64x::splat(1.0));
        for i in 0..L {
            self.contact[i] |= hit[i];
        }
        ControlFlow::Continue(())
    }

    /// J·v at stage c, the stage state `x`, as the dual evaluation of the same code.
    #[inline(always)]
    fn jvp(&self, c: usize, x: &[F64x<L>; N_STATE], v: &[F64x<L>; N_STATE]) -> [F64x<L>; N_STATE] {
        let st = STAGE_HALF_STEP[c];
        let zero = F64x::splat(0.0);
        let mut sd = [Dual::new(zero, zero); N_STATE];
        crate::each_state!(j => {
            sd[j] = Dual::new(x[j], v[j]);
        });
        let mut od = sd;
        rhs_core(self.rc, &self.tt[st], &self.pt[st], self.lambda, &sd, &mut od);
        let mut r = [zero; N_STATE];
        crate::each_state!(j => {
            r[j] = od[j].du;
        });
        r
    }
}

impl<const L: usize> MeshEval<F64x<L>> {
    fn zero_lanes() -> Self {
        MeshEval { mesh_force: F64x::splat(0.0), contact_force: F64x::splat(0.0), ecc2: F64x::splat(0.0) }
    }
}

/// A lane's work: a future that runs jobs on a [`LaneEngine`] of its slot.
pub type LaneTask<'t> = std::pin::Pin<Box<dyn std::future::Future<Output = ()> + 't>>;

/// What to do after a lane's task panicked: go on with another task in that lane (or
/// none), or stop the whole batch.
pub type AfterPanic<'t> = ControlFlow<(), Option<LaneTask<'t>>>;

/// The batch driver: keeps a task in every lane of `batch` (the kernel's width) while
/// `refill(lane)` gives one, polls each task until it waits on a step or ends, takes
/// every asked step in one [`Kernel::run`], and repeats until no lane has a task. A task
/// that panics is dropped (its step forgotten) and `on_panic(lane, payload)` says what
/// follows; the other lanes' tasks are untouched.
pub fn drive<'t>(
    kernel: Kernel,
    batch: &Batch,
    mut refill: impl FnMut(usize) -> Option<LaneTask<'t>>,
    mut on_panic: impl FnMut(usize, Box<dyn std::any::Any + Send>) -> AfterPanic<'t>,
) {
    let mut tasks: Vec<Option<LaneTask<'t>>> = (0..kernel.width()).map(|_| None).collect();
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
