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

/// The batch's columns, one per lane: where a running job's numbers live. The job's
/// coefficients and its stage-term tables are written when they change (once per period
/// for the time terms, once per table change for the phase terms), its state and
/// tangent vectors at each period start; a step reads and writes only the columns.
#[derive(Debug, Clone)]
struct Soa<const L: usize> {
    rc: RhsCoeffs<F64x<L>>,
    h: F64x<L>,
    bound: F64x<L>,
    /// N_s/2 of each lane's job: λ = −1 before it
    half: [usize; L],
    /// each lane's time terms on its half-step grid (rows past a lane's 2·N_s + 1 are not its)
    time: Vec<TimeTerms<F64x<L>>>,
    /// each lane's phase terms on the same grid
    phase: Vec<PhaseTerms<F64x<L>>>,
    /// the state: the start of the next step, the end state after it
    s: [F64x<L>; N_STATE],
    /// the first stage's evaluation of the last step
    e0: MeshEval<F64x<L>>,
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

macro_rules! soa_columns {
    ($name:ident { $($f:ident),* }) => {
        impl<const L: usize> $name<F64x<L>> {
            /// Writes one job's values into column l.
            #[inline(always)]
            fn set_lane(&mut self, l: usize, v: &$name) {
                $(self.$f.0[l] = v.$f;)*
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

/// Column values for lanes no job has used yet: a harmless finite model.
fn unused_time<const L: usize>() -> TimeTerms<F64x<L>> {
    let z = F64x::splat(0.0);
    TimeTerms { kh: F64x::splat(1.0), drive: z, unb_px: z, unb_py: z, unb_gx: z, unb_gy: z, z }
}

fn unused_phase<const L: usize>() -> PhaseTerms<F64x<L>> {
    let z = F64x::splat(0.0);
    PhaseTerms { lever: z, wear: z, compliance: z }
}

impl<const L: usize> Default for Soa<L> {
    fn default() -> Self {
        let z = F64x::splat(0.0);
        let one = F64x::splat(1.0);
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
            h: z,
            bound: one,
            half: [0; L],
            time: Vec::new(),
            phase: Vec::new(),
            s: [z; N_STATE],
            e0: MeshEval { mesh_force: z, contact_force: z, ecc2: z },
            tangents: Vec::new(),
            k: [0; L],
            step: [0; L],
            ask: [Phase::Idle; L],
            stages: Rk4Stages { x: [[z; N_STATE]; 4], next: [z; N_STATE] },
        }
    }
}

/// The `L` lanes of one batch driver (one thread owns it and every job in it).
#[derive(Debug, Default)]
pub struct Batch<const L: usize> {
    soa: RefCell<Soa<L>>,
}

impl<const L: usize> Batch<L> {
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
#[derive(Debug)]
pub struct LaneEngine<'a, const L: usize> {
    batch: &'a Batch<L>,
    lane: usize,
    /// stamps of the time and phase tables in the column (0: none yet)
    time: Cell<u64>,
    phase: Cell<u64>,
    /// the job's tangent vectors equal the column's
    synced: Cell<bool>,
}

impl<'a, const L: usize> LaneEngine<'a, L> {
    /// The engine of a new job in lane `lane` of `batch`.
    pub fn new(batch: &'a Batch<L>, lane: usize) -> Self {
        assert!(lane < L, "at most {L} lanes");
        LaneEngine { batch, lane, time: Cell::new(0), phase: Cell::new(0), synced: Cell::new(true) }
    }

    /// The column's tangent vectors into `tangents`.
    fn take_tangents(&self, b: &Soa<L>, tangents: &mut [State]) {
        let l = self.lane;
        for (v, t) in tangents.iter_mut().enumerate() {
            for j in 0..N_STATE {
                t[j] = b.tangents[v][j].0[l];
            }
        }
        self.synced.set(true);
    }

    /// `tangents` into the column.
    fn give_tangents(&self, b: &mut Soa<L>, tangents: &[State]) {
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

impl<const L: usize> StepEngine<GearSystem> for LaneEngine<'_, L> {
    fn begin(&self, sys: &GearSystem, s: &State, tangents: &[State]) {
        let l = self.lane;
        let mut b = self.batch.soa.borrow_mut();
        let ((ts, time), (ps, phase)) = sys.grid_terms();
        if ts != self.time.get() {
            b.rc.set_lane(l, &sys.model().rc);
            b.h.0[l] = sys.h();
            b.bound.0[l] = sys.bound();
            b.half[l] = sys.half();
            if b.time.len() < time.len() {
                b.time.resize(time.len(), unused_time());
            }
            for (c, t) in b.time.iter_mut().zip(time) {
                c.set_lane(l, t);
            }
            self.time.set(ts);
        }
        if ps != self.phase.get() {
            if b.phase.len() < phase.len() {
                b.phase.resize(phase.len(), unused_phase());
            }
            for (c, p) in b.phase.iter_mut().zip(phase) {
                c.set_lane(l, p);
            }
            self.phase.set(ps);
        }
        for j in 0..N_STATE {
            b.s[j].0[l] = s[j];
        }
        self.give_tangents(&mut b, tangents);
    }

    async fn step(&self, sys: &GearSystem, k: usize, s: &State, tangents: &mut [State], lend: bool) -> StepResult<MeshEval> {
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
                    let e = &b.e0;
                    return Ok((
                        next,
                        MeshEval { mesh_force: e.mesh_force.0[l], contact_force: e.contact_force.0[l], ecc2: e.ecc2.0[l] },
                    ));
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
            Lanes::Fixed(4) if has_avx2() => k(Isa::Avx2, 4),
            Lanes::Fixed(n) => k(Isa::Baseline, n),
            Lanes::Auto if has_avx512() => k(Isa::Avx512, 8),
            Lanes::Auto if has_avx2() => k(Isa::Avx2, 4),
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
    /// path) for one job. A narrower width keeps the instruction set when its vectors are
    /// not wider than the lanes (AVX2 for 4 lanes of AVX-512F), else the baseline.
    pub fn fit(self, jobs: u64) -> Option<Kernel> {
        let width = [2, 4, 8].into_iter().find(|&w| w as u64 >= jobs).unwrap_or(8).min(self.width);
        if jobs <= 1 {
            return None;
        }
        if width == self.width {
            return Some(self);
        }
        let isa = match (self.isa, width) {
            (Isa::Avx512 | Isa::Avx2, 4) => Isa::Avx2,
            _ => Isa::Baseline,
        };
        Kernel::new(isa, width)
    }

    /// Takes the asked steps of `batch` at once ([`batch_body`]). A panic inside the
    /// kernel leaves every asked step to be taken scalar by its job.
    pub fn run<const L: usize>(self, batch: &Batch<L>) {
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
        let b: &mut Soa<L> = $b;
        let mut kk = 0;
        for l in 0..L {
            if b.ask[l] == Phase::Asked {
                kk = kk.max(b.step[l]);
            }
        }
        let mut sel = [false; L];
        let mut lam = [0.0; L];
        for l in 0..L {
            sel[l] = b.ask[l] == Phase::Asked && b.step[l] == kk;
            lam[l] = if kk < b.half[l] { -1.0 } else { 1.0 };
        }
        let i = 2 * kk;
        let zero = F64x::<L>::splat(0.0);
        let mut stages = BatchStages {
            rc: &b.rc,
            tt: [&b.time[i], &b.time[i + 1], &b.time[i + 2]],
            pt: [&b.phase[i], &b.phase[i + 1], &b.phase[i + 2]],
            lambda: F64x(lam),
            e0: MeshEval { mesh_force: zero, contact_force: zero, ecc2: zero },
            contact: [false; L],
        };
        let h = b.h;
        let out = &mut b.stages;
        rk4_step(&b.s, h, out, |c, x, dx| stages.eval(c, x, dx));
        let mut ok = sel;
        let mut stop = [None; L];
        for l in 0..L {
            if stages.contact[l] {
                stop[l] = Some(StopReason::BearingContact);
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
unsafe fn batch_avx512<const L: usize>(b: &mut Soa<L>) {
    batch_body!(b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn batch_avx2<const L: usize>(b: &mut Soa<L>) {
    batch_body!(b)
}

/// The batch step in `L` lanes on the baseline target.
fn batch_baseline<const L: usize>(b: &mut Soa<L>) {
    batch_body!(b)
}

/// The stage evaluations of a batch step: the same right-hand side for every lane,
/// with the contact test of each stage kept per lane.
struct BatchStages<'a, const L: usize> {
    rc: &'a RhsCoeffs<F64x<L>>,
    tt: [&'a TimeTerms<F64x<L>>; 3],
    pt: [&'a PhaseTerms<F64x<L>>; 3],
    lambda: F64x<L>,
    e0: MeshEval<F64x<L>>,
    contact: [bool; L],
}

impl<const L: usize> BatchStages<'_, L> {
    #[inline(always)]
    fn eval(&mut self, c: usize, x: &[F64x<L>; N_STATE], dx: &mut [F64x<L>; N_STATE]) -> ControlFlow<()> {
        let st = STAGE_HALF_STEP[c];
        let e = rhs_core(self.rc, self.tt[st], self.pt[st], self.lambda, x, dx);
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
        rhs_core(self.rc, self.tt[st], self.pt[st], self.lambda, &sd, &mut od);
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
pub fn drive<'t, const L: usize>(
    kernel: Kernel,
    batch: &Batch<L>,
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
