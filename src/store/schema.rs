//! The declared output schema: every table the engine writes is one list of columns
//! (name, Arrow type, unit, one-line description, axis label). The Arrow schema, the row
//! writer ([`super::Columns`]), `gearsweep columns`, `inspect`, the plot axis labels and
//! the column list of docs/OUTPUTS.md are generated from or checked against these lists.

use crate::model::{Params, RunSettings};
use arrow_schema::{DataType, Field};
use std::sync::{Arc, LazyLock};

/// The Arrow type of a column (with its nullability).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// UInt64, never null
    U64,
    /// UInt32, nullable
    U32,
    /// Float64, nullable
    F64,
    /// Utf8, nullable
    Str,
    /// Boolean, never null
    Bool,
    /// List<Float64>, nullable
    ListF64,
}

impl Kind {
    /// The Arrow data type.
    pub fn data_type(self) -> DataType {
        match self {
            Kind::U64 => DataType::UInt64,
            Kind::U32 => DataType::UInt32,
            Kind::F64 => DataType::Float64,
            Kind::Str => DataType::Utf8,
            Kind::Bool => DataType::Boolean,
            Kind::ListF64 => DataType::List(Arc::new(Field::new("item", DataType::Float64, true))),
        }
    }
    /// Whether the column may hold nulls.
    pub fn nullable(self) -> bool {
        !matches!(self, Kind::U64 | Kind::Bool)
    }
    /// The type as docs/OUTPUTS.md and `gearsweep columns` write it.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::U64 => "u64",
            Kind::U32 => "u32",
            Kind::F64 => "f64",
            Kind::Str => "string",
            Kind::Bool => "bool",
            Kind::ListF64 => "list<f64>",
        }
    }
}

/// One column: name, type, unit ("" for dimensionless), description and axis label.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// the column name (part of the interface)
    pub name: &'static str,
    /// its Arrow type
    pub kind: Kind,
    /// its unit, "" when dimensionless
    pub unit: &'static str,
    /// one line saying what it holds
    pub doc: &'static str,
    /// the axis label of a plot of it ("" = the description with the unit)
    pub label: &'static str,
}

impl Column {
    /// The Arrow field.
    pub fn field(&self) -> Field {
        Field::new(self.name, self.kind.data_type(), self.kind.nullable())
    }
    /// The axis label: the declared one, else "description (unit)".
    pub fn axis_label(&self) -> String {
        match (self.label, self.unit) {
            ("", "") => self.doc.to_string(),
            ("", u) => format!("{} ({u})", self.doc),
            (l, _) => l.to_string(),
        }
    }
}

const fn col(name: &'static str, kind: Kind, unit: &'static str, doc: &'static str, label: &'static str) -> Column {
    Column { name, kind, unit, doc, label }
}
const fn f(name: &'static str, unit: &'static str, doc: &'static str, label: &'static str) -> Column {
    col(name, Kind::F64, unit, doc, label)
}

/// A table: its name (the file is `<name>.parquet`), what one row is, and its columns.
#[derive(Debug, Clone, PartialEq)]
pub struct TableSchema {
    /// the table name
    pub name: &'static str,
    /// what one row is
    pub doc: &'static str,
    /// the columns in file order
    pub columns: Vec<Column>,
}

impl TableSchema {
    /// The column of that name.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }
    /// The Arrow fields in file order.
    pub fn fields(&self) -> Vec<Field> {
        self.columns.iter().map(Column::field).collect()
    }
}

const JOB_ID: Column = col("job_id", Kind::U64, "", "job id (0 … N−1 in plan order)", "job id");

/// The 18 state columns of a Poincaré or trajectory row: 9 positions, 9 velocities.
const STATE: [Column; 18] = [
    f("x1", "", "pinion journal x / c_b", "X1 (journal centre / c_b)"),
    f("y1", "", "pinion journal y / c_b", "Y1 (journal centre / c_b)"),
    f("xp", "", "pinion centre x / c_b", "Xp (gear centre / c_b)"),
    f("yp", "", "pinion centre y / c_b", "Yp (gear centre / c_b)"),
    f("x2", "", "gear journal x / c_b", "X2 (journal centre / c_b)"),
    f("y2", "", "gear journal y / c_b", "Y2 (journal centre / c_b)"),
    f("xg", "", "gear centre x / c_b", "Xg (gear centre / c_b)"),
    f("yg", "", "gear centre y / c_b", "Yg (gear centre / c_b)"),
    f("xh", "", "dynamic transmission error Xh = DTE / b_c", "Xh = DTE / b_c"),
    f("dx1", "", "dX1/dτ", "X1' (d/dτ)"),
    f("dy1", "", "dY1/dτ", "Y1' (d/dτ)"),
    f("dxp", "", "dXp/dτ", "Xp' (d/dτ)"),
    f("dyp", "", "dYp/dτ", "Yp' (d/dτ)"),
    f("dx2", "", "dX2/dτ", "X2' (d/dτ)"),
    f("dy2", "", "dY2/dτ", "Y2' (d/dτ)"),
    f("dxg", "", "dXg/dτ", "Xg' (d/dτ)"),
    f("dyg", "", "dYg/dτ", "Yg' (d/dτ)"),
    f("dxh", "", "dXh/dτ", "Xh' (d/dτ)"),
];

/// The columns of `runs` after the parameters and run settings.
const RUNS_RESULTS: [Column; 56] = [
    col("system", Kind::Str, "", "pipeline: I, II or III (MODEL.md section 10)", ""),
    col("status", Kind::Str, "", "ok, bearing_contact, diverged, non_finite or panic", ""),
    f("stop_tau", "", "τ of the step that failed (null when ok)", "stop time τ"),
    f("top_lyapunov", "1/τ", "top Lyapunov exponent of the recorded window", "top Lyapunov exponent (1/τ)"),
    f(
        "top_lyapunov_err",
        "1/τ",
        "standard error of top_lyapunov: the scatter of its estimates over 10 consecutive batches of the window, over √10",
        "error of the top Lyapunov exponent (1/τ)",
    ),
    col("lyapunov_spectrum", Kind::ListF64, "1/τ", "the first lyapunov_spectrum exponents, largest first", ""),
    col(
        "motion",
        Kind::Str,
        "",
        "periodic, quasi_periodic, chaotic, stopped or unresolved (from the recorded Poincaré points)",
        "",
    ),
    col("motion_n", Kind::U32, "", "periodic: the period n (nT); null for every other motion", "period n"),
    col("motion_groups", Kind::U32, "", "quasi_periodic: the groups of Poincaré points visited in turn; else null", "groups of a quasi-periodic row"),
    f(
        "poincare_spread",
        "",
        "largest distance of Poincaré points motion_n periods apart (periodic), else the smallest over n ≤ max_period",
        "Poincaré spread",
    ),
    col(
        "poincare_spreads",
        Kind::ListF64,
        "",
        "spread(n), the largest distance of Poincaré points n periods apart, for n = 1 … max_period (as far as the record has pairs): re-threshold motion_tol without re-running",
        "",
    ),
    f("test01_K", "", "the 0-1 test for chaos on the Poincaré Xh (≈ 0 regular, ≈ 1 chaotic)", "0-1 test K"),
    col(
        "floquet_re",
        Kind::ListF64,
        "",
        "[outputs] floquet: real parts of the orbit's multipliers (its map over floquet_window mesh periods) per motion_n periods: modulus |μ|^(motion_n/floquet_window), sign and phase of the orbit's own; largest modulus first, those above round-off only; null unless periodic",
        "",
    ),
    col("floquet_im", Kind::ListF64, "", "imaginary parts of the same multipliers, in the same order (+im first of a pair)", ""),
    f("floquet_max", "", "the largest multiplier modulus (< 1: the periodic orbit is stable); null unless floquet_re is", "largest Floquet multiplier |μ|"),
    col(
        "floquet_window",
        Kind::U32,
        "",
        "the mesh periods of the map the multipliers are of: the orbit's period lcm(motion_n, forcing_period), or, above floquet_periods, the backlash's exact part lcm(motion_n, q^N_f)",
        "multiplier window",
    ),
    f(
        "floquet_err",
        "",
        "with the backlash's window: the distance of the next window's leading multiplier from this one's (the unbalances' share); null for the orbit's whole period",
        "multiplier error",
    ),
    col(
        "settled",
        Kind::Str,
        "",
        "the verdict judged on the record's two halves: yes (same motion and period, λ1 within 3 standard errors), no (settle_note says how they differ), null when not judged (not ok, or a record under 100 periods)",
        "",
    ),
    col("settle_note", Kind::Str, "", "why settled is no, or why it was not judged; null when yes", ""),
    col(
        "extra_records",
        Kind::U32,
        "",
        "[run] settle_extend: the records of `record` periods run after the first while its halves disagreed (the last is the one reported; 0: the first settled); null without settle_extend or outside System II",
        "",
    ),
    col(
        "forcing_period",
        Kind::U32,
        "",
        "T̄_F/T̄: the mesh periods after which the right-hand side repeats, lcm(q^N_f, z_p, z_g) with γ = p/q (MODEL.md section 6); null when quasi-periodic",
        "forcing period",
    ),
    col(
        "system_i_at",
        Kind::Str,
        "",
        "[system_i]: the reference point System I ran at instead of the row's parameters (e.g. \"Omega = 1.82\"), so every row's System II or III has that System I's tables; null: the row's own System I",
        "",
    ),
    col(
        "attractor",
        Kind::U32,
        "",
        "basin maps (x0_* axes): jobs of the same parameters share a number when their Poincaré sets coincide; else null",
        "attractor",
    ),
    col("direction", Kind::Str, "", "with seed_from_previous: up or down, the way the chain walks the first axis; else null", ""),
    col("level", Kind::U32, "", "the [refine] level that made the job: 0 for the grid as written, k for the points level k added", "refinement level"),
    col(
        "initial_state",
        Kind::ListF64,
        "",
        "the 18 state entries the job's trajectory started from: System I's start (section 6, x0_* axes), or with seed_from_previous the previous job's final state",
        "",
    ),
    col(
        "initial_period",
        Kind::U64,
        "",
        "the mesh period the job's trajectory started at: 0, or with seed_from_previous its predecessor's final_period (System II or III, or a System I job, continue there)",
        "",
    ),
    f("rms_xh", "", "RMS of Xh over the recorded steps", "RMS of Xh"),
    f("std_xh", "", "standard deviation of Xh over the recorded steps", "standard deviation of Xh"),
    f("mean_xh", "", "mean of Xh over the recorded steps", "mean of Xh"),
    f("rms_x1", "", "RMS of X1 over the recorded steps", ""),
    f("rms_y1", "", "RMS of Y1 over the recorded steps", ""),
    f("rms_xp", "", "RMS of Xp over the recorded steps", ""),
    f("rms_yp", "", "RMS of Yp over the recorded steps", ""),
    f("rms_x2", "", "RMS of X2 over the recorded steps", ""),
    f("rms_y2", "", "RMS of Y2 over the recorded steps", ""),
    f("rms_xg", "", "RMS of Xg over the recorded steps", ""),
    f("rms_yg", "", "RMS of Yg over the recorded steps", ""),
    f("mean_force_N", "N", "mean mesh force of System I's sampled period(s)", "mean force (N)"),
    f("max_force_N", "N", "largest mesh force of System I's sampled period(s)", "max force (N)"),
    f("min_force_N", "N", "smallest mesh force of System I's sampled period(s)", "min force (N)"),
    f("flash_max_K", "K", "largest binned flash temperature of System I", "flash max (K)"),
    f("flash_mean_K", "K", "mean binned flash temperature of System I", "flash mean (K)"),
    f("flash_at_mean_force_K", "K", "flash temperature at the mean force (section 7)", "flash at mean force (K)"),
    f("wear_initial_max_um", "µm", "largest initial wear depth H_initial", "wear initial max (μm)"),
    f("wear_initial_mean_um", "µm", "mean initial wear depth H_initial", "wear initial mean (μm)"),
    f("wear_dynamic_max_um", "µm", "largest dynamic wear depth after the last round (System III)", "wear dynamic max (μm)"),
    f("wear_dynamic_mean_um", "µm", "mean dynamic wear depth after the last round (System III)", "wear dynamic mean (μm)"),
    f("max_eccentricity", "", "largest journal eccentricity over every step (clearance units)", ""),
    f("max_h_rho", "", "largest h·ρ(J) over the recorded period ends (step-size guard)", ""),
    col("step_warning", Kind::Bool, "", "max_h_rho > 2.5: the step may be too coarse", ""),
    col("periods_done", Kind::U64, "", "mesh periods completed from the start of the job", ""),
    col("final_period", Kind::U64, "", "the mesh period final_state is at: where the next job of a seed_from_previous chain continues", ""),
    col("final_state", Kind::ListF64, "", "the 18 state entries at the end (or before the failing step)", ""),
    col("message", Kind::Str, "", "why the status is not ok, where stop_tau does not say it; for an unresolved motion, which indicators disagreed and what would resolve it", ""),
    f("elapsed_s", "s", "wall time of the job (the one column that measures time)", ""),
];

fn runs() -> TableSchema {
    let mut columns = vec![JOB_ID];
    columns.extend(Params::NAMES.iter().zip(Params::DOCS).map(|(&n, &d)| f(n, "", d, "")));
    columns.extend(RunSettings::NAMES.iter().zip(RunSettings::DOCS).map(|(&n, &d)| f(n, "", d, "")));
    columns.extend(RUNS_RESULTS);
    TableSchema { name: "runs", doc: "one row per job: its parameters, run settings, status and reductions", columns }
}

fn with_state(name: &'static str, doc: &'static str, head: &[Column]) -> TableSchema {
    let mut columns = head.to_vec();
    columns.extend(STATE);
    TableSchema { name, doc, columns }
}

/// The columns of a converged orbit, in `branches` and `curves` alike: its stability,
/// multipliers, response, contacts, System I's outcome and the corrector's last step.
const ORBIT: [Column; 10] = [
    col("unstable", Kind::U32, "", "how many multipliers lie outside the unit circle (0: stable)", "unstable multipliers"),
    f("mu_max", "", "the leading multiplier's modulus (of the orbit's whole period)", "leading |μ|"),
    col(
        "mu_re",
        Kind::ListF64,
        "",
        "every multiplier of the orbit's map (its whole period), real parts, largest modulus first",
        "",
    ),
    col("mu_im", Kind::ListF64, "", "their imaginary parts, in the same order", ""),
    f("response", "", "RMS of Xh over the orbit (step ends)", "RMS of Xh over the orbit"),
    col(
        "switches",
        Kind::U32,
        "",
        "the orbit's contact-state changes (Xh through ±b̄ at the step ends, over its period)",
        "contact-state changes",
    ),
    f("gap_min", "", "the nearest a step end comes to Xh = ±b̄ (b_c units)", ""),
    f(
        "wear_initial_max_um",
        "µm",
        "System I's largest initial wear at the point's parameter (the system's outcome)",
        "wear initial max (μm)",
    ),
    col("iterations", Kind::U32, "", "the corrector's Newton iterations", ""),
    f("residual", "", "the largest entry of the shooting residual at the point", ""),
];

/// The columns of `branches` before the orbit's.
const BRANCH_FIRST: [Column; 13] = [
    JOB_ID,
    col(
        "branch",
        Kind::U32,
        "",
        "0: the branch through the job's orbit; 1, 2, …: the doubled branches switched onto at period doublings",
        "branch",
    ),
    col(
        "point",
        Kind::U32,
        "",
        "the point's index along its branch, from 0 (the start); null on a branch that has no point",
        "point",
    ),
    col("parent_branch", Kind::U32, "", "a switched branch: the branch of the period doubling it starts at; else null", ""),
    col("parent_point", Kind::U32, "", "a switched branch: the point of that period doubling; else null", ""),
    col("parameter", Kind::Str, "", "the parameter the branch follows ([continue] parameter)", ""),
    f("p", "", "the parameter's value at the point", "continuation parameter"),
    col("status", Kind::Str, "", "ok: a converged orbit; failed: the branch has no point (end says why)", ""),
    col(
        "special",
        Kind::Str,
        "",
        "start, fold, branch_point, period_doubling, neimark_sacker, grazing or end; null for a regular point",
        "",
    ),
    f("p_err", "", "a located point: its last change in the parameter (or the bracket a failed location left); else null", ""),
    col("periods", Kind::U32, "", "the orbit's period in mesh periods T̄: lcm(n, T̄_F/T̄), twice per doubling", "orbit period (T̄)"),
    col("segments", Kind::U32, "", "the shooting segments the period is cut into", ""),
    col(
        "section_period",
        Kind::U64,
        "",
        "the mesh period n0 of the section the orbit is shot from (its phase in the forcing)",
        "",
    ),
];

/// The columns of `branches` after the orbit's, before the state at the section.
const BRANCH_LAST: [Column; 7] = [
    f("ds", "", "the arclength step that reached the point (over x_0 and p)", ""),
    f("s", "", "the predictor's arclength from base (a located point's: the locator's last)", ""),
    col("base", Kind::U32, "", "the point this one was corrected from (the last regular point before it); null for a start", ""),
    col("end", Kind::Str, "", "on a branch's last row: why the branch ended", ""),
    col("xs", Kind::ListF64, "", "every segment's start state, 18 entries each: what verify re-derives the next points from", ""),
    col("tangent", Kind::ListF64, "", "the unit tangent over (xs, p) at a start or regular point; null at a located point", ""),
    f("tangent_norm", "", "the tangent's norm over (x_0, p), 1 up to round-off (null with the tangent)", ""),
];

/// The columns of `curves` before the orbit's.
const CURVE_FIRST: [Column; 12] = [
    JOB_ID,
    col("curve", Kind::U32, "", "the curve's index in the job", "curve"),
    col("branch", Kind::U32, "", "the branch (of branches.parquet) whose special point the curve starts from", ""),
    col("point", Kind::U32, "", "that point's index along the branch", ""),
    col("kind", Kind::Str, "", "fold or period_doubling: the bifurcation the curve follows", ""),
    col("parameter", Kind::Str, "", "the second parameter ([continue.curve] parameter)", ""),
    f("towards", "", "the end of the second parameter's range the curve runs towards", ""),
    col(
        "k",
        Kind::U32,
        "",
        "the point's index along the curve, from 0 (the branch's point); null on a curve without points",
        "k",
    ),
    f("p2", "", "the second parameter's value at the point", "second parameter"),
    col("status", Kind::Str, "", "ok: a located point; failed: the curve has no point (end says why)", ""),
    f("p", "", "the branch's parameter ([continue] parameter) where the bifurcation is", "continuation parameter"),
    f("p_err", "", "the location's last change in p", ""),
];

/// The columns of `curves` after the orbit's.
const CURVE_LAST: [Column; 5] = [
    f("s", "", "the locator's last arclength in its slice", ""),
    col("xs", Kind::ListF64, "", "every segment's start state at the point, 18 entries each", ""),
    f("before_p", "", "p at the regular point of the slice nearest margin before it: where the next slice starts", ""),
    col("before_xs", Kind::ListF64, "", "every segment's start state there (what verify re-derives the next point from)", ""),
    col("end", Kind::Str, "", "on a curve's last row: why the curve ended", ""),
];

fn build() -> [TableSchema; 8] {
    let k_tau = [
        JOB_ID,
        col("k", Kind::U32, "", "recorded period (or round) index, from 0", "recorded period k"),
        f("tau", "", "dimensionless time τ = ω_n·t", "dimensionless time τ = ω_n·t"),
    ];
    [
        with_state("poincare", "one row per recorded period end: the state there", &k_tau),
        TableSchema {
            name: "spectrum",
            doc: "one row per line of the amplitude spectrum of Xh",
            columns: vec![
                JOB_ID,
                f("freq_ratio", "", "frequency in multiples of the mesh frequency f / f_m", "frequency f / f_m"),
                f("amplitude", "", "single-sided amplitude of Xh (Hann window)", "amplitude of Xh"),
            ],
        },
        TableSchema {
            name: "tables",
            doc: "one row per mesh-phase bin of System I's sampled period or of a System III round",
            columns: vec![
                JOB_ID,
                col("stage", Kind::Str, "", "system_i or round", ""),
                col("round", Kind::U32, "", "the round (null for system_i)", "round (mesh periods of System III)"),
                col("bin", Kind::U32, "", "bin index j of N_w", ""),
                f(
                    "phase",
                    "",
                    "bin centre (j + ½)/N_w as a fraction of the mesh period",
                    "mesh phase φ (fraction of the mesh period)",
                ),
                f("mesh_force_N", "N", "binned contact force", "mesh force (N)"),
                f("flash_K", "K", "flash temperature", "flash (K)"),
                f("thermal_compliance", "", "thermal compliance c̄_Δ", "thermal compliance c̄_Δ"),
                f("wear_um", "µm", "wear depth (initial for system_i, cumulative dynamic for rounds)", "wear (μm)"),
            ],
        },
        TableSchema {
            name: "rounds",
            doc: "one row per System III round",
            columns: vec![
                JOB_ID,
                col("round", Kind::U32, "", "the round, from 0", "round (mesh periods of System III)"),
                f("wear_max_um", "µm", "largest cumulative dynamic wear depth", "wear max (μm)"),
                f("wear_mean_um", "µm", "mean cumulative dynamic wear depth", "wear mean (μm)"),
                f("flash_max_K", "K", "largest flash temperature of the round", "flash max (K)"),
                f("rms_xh", "", "RMS of Xh over the round", "RMS of Xh"),
                f("xh_end", "", "Xh at the end of the round", "Xh at the round end"),
            ],
        },
        with_state("trajectory", "one row per state sample of the recorded window", &k_tau),
        with_state(
            "branches",
            "[continue]: one row per point of a followed branch of periodic orbits: its parameter, stability, multipliers, response and the state at the section",
            &[&BRANCH_FIRST[..], &ORBIT, &BRANCH_LAST].concat(),
        ),
        TableSchema {
            name: "curves",
            doc: "[continue.curve]: one row per point of a two-parameter curve of a branch's fold or period doubling: both parameters, the located orbit and its multipliers",
            columns: [&CURVE_FIRST[..], &ORBIT, &CURVE_LAST].concat(),
        },
        runs(),
    ]
}

static SCHEMAS: LazyLock<[TableSchema; 8]> = LazyLock::new(build);

fn build_bifurcations() -> TableSchema {
    let s = |name, doc| col(name, Kind::Str, "", doc, "");
    TableSchema {
        name: "bifurcations",
        doc: "one row per transition between neighbouring points of a line of the first axis (derived from runs at compaction and merge)",
        columns: vec![
            s("axis", "the first axis's parameter: the line runs along it"),
            s("at", "the other axes' values on this line, as `name = value` (empty for a 1-D sweep)"),
            col("at_values", Kind::ListF64, "", "the other axes' values, in grid order", ""),
            s("direction", "up or down (a seed_from_previous chain), both (an end of a hysteresis band), else null"),
            f("a", "", "the bracket's lower end: the value of the axis at the lower point", ""),
            f("b", "", "the bracket's upper end", ""),
            f("width", "", "b − a: how well the transition is located", "bracket width"),
            f("located", "", "the located value, the bracket's midpoint", ""),
            col("level", Kind::U32, "", "the finer [refine] level of the two points", ""),
            s("kind", "period_doubling, fold, neimark_sacker, chaos_onset, chaos_exit, attractor_switch, model_change or other"),
            s("reason", "the evidence the kind rests on, or why it is other"),
            s("side_a", "the verdict at a: periodic nT, quasi_periodic (g groups), chaotic, unresolved, stopped, or the status"),
            s("side_b", "the verdict at b"),
            col("job_a", Kind::U64, "", "the job at a (its runs row)", ""),
            col("job_b", Kind::U64, "", "the job at b", ""),
            f("lambda_a", "1/τ", "top Lyapunov exponent at a", ""),
            f("lambda_b", "1/τ", "top Lyapunov exponent at b", ""),
            f("multiplier_re", "", "the Floquet multiplier the kind rests on (real part), if one does", ""),
            f("multiplier_im", "", "its imaginary part", ""),
            f("response_a", "", "the response compared for jumps (rms_xh) at a", ""),
            f("response_b", "", "the response at b", ""),
        ],
    }
}

static BIFURCATIONS: LazyLock<TableSchema> = LazyLock::new(build_bifurcations);

/// The schema of `bifurcations.parquet`, the one table derived from the others' rows.
pub fn bifurcations() -> &'static TableSchema {
    &BIFURCATIONS
}

/// Every table, in writing order (`runs` last: a part is complete once its runs file exists).
pub fn tables() -> &'static [TableSchema; 8] {
    &SCHEMAS
}

/// The table of that name.
pub fn table(name: &str) -> Option<&'static TableSchema> {
    SCHEMAS.iter().find(|t| t.name == name)
}

/// The column of that name in the first table that has it (runs first).
pub fn find_column(name: &str) -> Option<&'static Column> {
    let runs = table("runs").into_iter();
    runs.chain(SCHEMAS.iter()).find_map(|t| t.column(name))
}

/// The column list as Markdown, one section per table: what docs/OUTPUTS.md shows and
/// `gearsweep columns` prints. Parameters and run settings are summarised in one line.
pub fn markdown() -> String {
    let mut out = String::new();
    let settable = Params::NAMES.len() + RunSettings::NAMES.len();
    for t in tables().iter().chain(std::iter::once(bifurcations())) {
        out.push_str(&format!("`{}.parquet`: {}.\n\n| column | type | unit | what |\n|---|---|---|---|\n", t.name, t.doc));
        let mut params_written = false;
        let mut state_written = false;
        for c in &t.columns {
            if STATE.iter().any(|s| s.name == c.name) {
                if !state_written {
                    out.push_str(
                        "| `x1` `y1` `xp` `yp` `x2` `y2` `xg` `yg` `xh`, then `dx1` … `dxh` | f64 | | \
                         the state: journal and gear centres / c_b, Xh = DTE / b_c, then their d/dτ |\n",
                    );
                    state_written = true;
                }
                continue;
            }
            let is_param = t.name == "runs" && (Params::NAMES.contains(&c.name) || RunSettings::NAMES.contains(&c.name));
            if is_param {
                if !params_written {
                    out.push_str(&format!(
                        "| every parameter and run setting ({settable}, by its MODEL.md name) | f64 | | the job's value |\n"
                    ));
                    params_written = true;
                }
                continue;
            }
            out.push_str(&format!("| `{}` | {} | {} | {} |\n", c.name, c.kind.as_str(), c.unit, c.doc));
        }
        out.push('\n');
    }
    out
}

/// Compact value text: up to 6 significant digits, no trailing zeros.
pub fn fmt_value(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() { "–".into() } else { format!("{x}") };
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{x:.5e}");
    }
    let decimals = (5 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}
