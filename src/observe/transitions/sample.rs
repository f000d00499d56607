//! A line's points, the kinds of transition and the transitions themselves, with the
//! constants the evidence is measured by.

use crate::integrate::floquet::Multiplier;
use crate::observe::regime::Motion;

/// How close (in the complex plane) a multiplier on the stable side of a bracket must be
/// to its crossing point (−1, +1 or the unit circle) to count as evidence: a multiplier
/// moves about linearly with the parameter, so within a bracket of the level-0 spacing
/// of a sweep fine enough to resolve the motion it is within a few tenths; every
/// refinement level halves the distance. The multiplier itself is in the table.
pub const WINDOW: f64 = 0.2;

/// spread(n) on the 2n side, in multiples of motion_tol, that shows the nT orbit split
/// in two without multipliers: twice the band the classifier accepts as one point.
pub const SPLIT: f64 = 2.0;

/// A change of the response between neighbours is a jump when it exceeds this many
/// times the line's median rate of change times its largest spacing (the level-0 step
/// of a refined line), and motion_tol: more than ten typical grid steps' worth of
/// change in one step. It does not shrink as a bracket does, so the square-root
/// approach of a response to its fold, steep over a fine bracket but small, is not
/// one, while the jump off the fold's end stays one at every refinement level.
pub const JUMP: f64 = 10.0;

/// How far beyond the unit circle the largest multiplier must be to have left it: a
/// neutral pair (an undamped oscillator) sits on the circle to round-off, 10⁻¹² or so,
/// on either side.
pub const CIRCLE: f64 = 1e-6;

/// One point of a line: what its runs row says.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// the value of the line's parameter
    pub x: f64,
    /// its job id
    pub job: u64,
    /// the refinement level that made it
    pub level: u32,
    /// its status (`ok` or why it stopped)
    pub status: String,
    /// its motion
    pub motion: Motion,
    /// the period of a periodic row
    pub period: Option<u32>,
    /// the groups of a quasi-periodic row
    pub groups: Option<u32>,
    /// the top Lyapunov exponent, if computed
    pub lambda: Option<f64>,
    /// spread(n), n = 1 …
    pub spreads: Vec<f64>,
    /// the orbit's multipliers, largest modulus first (read them through
    /// [`Sample::multipliers`], which drops uncertain ones)
    pub floquet: Option<Vec<Multiplier>>,
    /// the distance of the leading multipliers of two consecutive windows, where the
    /// orbit's whole period was too long (`None`: the whole period, exact)
    pub floquet_err: Option<f64>,
    /// the response compared for jumps (the gear: rms_xh)
    pub response: Option<f64>,
    /// the run's motion_tol
    pub motion_tol: f64,
    /// the run's lyapunov_tol
    pub lyapunov_tol: f64,
    /// whether the record's two halves agree (`None`: not judged)
    pub settled: Option<bool>,
    /// System I's outcome the system under study rests on (the gear: its initial wear
    /// table's maximum, µm); `None` for a System I line
    pub system_i: Option<f64>,
    /// the forcing's period in mesh periods (`None`: quasi-periodic)
    pub forcing_period: Option<u32>,
    /// the way the point's seeded chain walks the line (`None`: it starts afresh)
    pub seeded: Option<Walk>,
}

/// The way a seeded line is walked: each point continues its predecessor's orbit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Walk {
    /// towards larger x
    Up,
    /// towards smaller x
    Down,
}

/// The largest `floquet_err` at which a point's multipliers are evidence: half the
/// [`WINDOW`] a multiplier must be within of its crossing point, so that a multiplier
/// counted as near −1, +1 or the circle is so by more than its own uncertainty.
pub const FLOQUET_TRUST: f64 = WINDOW / 2.0;

impl Sample {
    /// The verdict neighbours are compared on.
    pub(super) fn verdict(&self) -> (&str, Motion, Option<u32>, Option<u32>) {
        (&self.status, self.motion, self.period, self.groups)
    }
    /// "periodic 2T", "quasi_periodic (3 groups)", "chaotic", "bearing_contact".
    pub fn describe(&self) -> String {
        if self.status != "ok" {
            return self.status.clone();
        }
        match (self.motion, self.period, self.groups) {
            (Motion::Periodic, Some(n), _) => format!("periodic {n}T"),
            (Motion::QuasiPeriodic, _, Some(g)) => format!("quasi_periodic ({g} groups)"),
            (m, _, _) => m.as_str().to_string(),
        }
    }
    /// The multipliers as evidence: `None` without them, or when two windows' leading
    /// multipliers differ by more than [`FLOQUET_TRUST`].
    pub fn multipliers(&self) -> Option<&[Multiplier]> {
        self.floquet.as_deref().filter(|_| self.floquet_err.is_none_or(|e| e <= FLOQUET_TRUST))
    }
    pub(super) fn chaotic(&self) -> bool {
        self.status == "ok" && self.motion == Motion::Chaotic
    }
}

/// The kind of a transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// n → 2n, a real multiplier through −1
    PeriodDoubling,
    /// a real multiplier through +1, a jump, or the ends of a hysteresis band
    Fold,
    /// a complex pair through the unit circle, periodic → quasi-periodic
    NeimarkSacker,
    /// λ1 through lyapunov_tol into chaos (increasing parameter)
    ChaosOnset,
    /// λ1 through lyapunov_tol out of chaos (increasing parameter)
    ChaosExit,
    /// a jump between two attractors where the orbit left is still stable (its
    /// multipliers not approaching the circle): a basin boundary crossed
    AttractorSwitch,
    /// System I's outcome (the system II or III is built from) differs across the
    /// bracket: the two sides are different systems
    ModelChange,
    /// a change none of these explains
    Other,
}

impl Kind {
    /// The value of the `kind` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::PeriodDoubling => "period_doubling",
            Kind::Fold => "fold",
            Kind::NeimarkSacker => "neimark_sacker",
            Kind::ChaosOnset => "chaos_onset",
            Kind::ChaosExit => "chaos_exit",
            Kind::AttractorSwitch => "attractor_switch",
            Kind::ModelChange => "model_change",
            Kind::Other => "other",
        }
    }
    /// Every kind, in the order tables and plots list them.
    pub const ALL: [Kind; 8] = [
        Kind::PeriodDoubling,
        Kind::Fold,
        Kind::NeimarkSacker,
        Kind::ChaosOnset,
        Kind::ChaosExit,
        Kind::AttractorSwitch,
        Kind::ModelChange,
        Kind::Other,
    ];
}

/// One transition between neighbours `a` < `b` (indices into the line).
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// the lower point's index
    pub a: usize,
    /// the upper point's index
    pub b: usize,
    /// its kind
    pub kind: Kind,
    /// the evidence, or why it is `other`
    pub reason: String,
    /// the multiplier the kind rests on, if one does
    pub multiplier: Option<Multiplier>,
}
