//! The `[refine]` table of a spec: how many times the intervals (1-D) or
//! cells (2-D) of the leading range axes may be halved where neighbours disagree, and
//! on which runs columns they must agree.

use super::{Axis, Ctx, SpecError};
use crate::store::schema::{self, Kind};
use toml::{Table, Value};

/// The most levels a spec may ask for: 2^12 = 4096 points per level-0 interval.
pub const MAX_LEVELS: u32 = 12;

/// The keys of `[refine]`.
pub const REFINE_KEYS: [&str; 2] = ["levels", "on"];

/// The default `on`: a boundary is where the motion class, its period or a quasi-periodic
/// row's group count changes.
pub const DEFAULT_ON: [&str; 3] = ["motion", "motion_n", "motion_groups"];

/// With `[outputs] floquet`, the default `on` also takes the orbit's leading multiplier
/// through the unit circle (beyond it by more than the finder's `CIRCLE`, 10⁻⁶), so that
/// a fold or a Neimark–Sacker crossing with the verdict unchanged is located as sharply
/// as a change of label.
pub const DEFAULT_ON_FLOQUET: (&str, f64) = ("floquet_max", 1.0 + 1e-6);

/// One column neighbours must agree on.
#[derive(Debug, Clone, PartialEq)]
pub enum OnRule {
    /// a string, integer or boolean column: equal values (null equals null)
    Column(String),
    /// a numeric column: both above `above`, or both not (NaN and null are a third side)
    Above {
        /// the column
        column: String,
        /// the threshold
        above: f64,
    },
}

impl OnRule {
    /// The column it reads.
    pub fn column(&self) -> &str {
        match self {
            OnRule::Column(c) | OnRule::Above { column: c, .. } => c,
        }
    }
}

/// A validated `[refine]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct Refine {
    /// how many times an interval or cell may be halved (0 … 12)
    pub levels: u32,
    /// the columns whose difference between neighbours marks a boundary
    pub on: Vec<OnRule>,
    /// the refined axes: the leading range axes of the grid, 1 or 2
    pub dims: usize,
}

/// Columns that cannot mark a boundary: the job's own number and level, its time, and
/// the basin label (assigned over the whole sweep when it is compacted, after every level).
const NOT_ON: [(&str, &str); 4] = [
    ("job_id", "every job has its own"),
    ("level", "it says which level made the job, not what the job found"),
    ("elapsed_s", "a time: refinement decisions must not depend on timing"),
    (
        "attractor",
        "the basin label is assigned over the whole sweep once it is compacted, after every level; refine a basin map on motion or motion_n",
    ),
];

pub(super) fn parse_refine(ctx: &Ctx, t: &Table, axes: &[Axis], floquet: bool) -> Result<Refine, SpecError> {
    for k in t.keys() {
        if !REFINE_KEYS.contains(&k.as_str()) {
            return Err(ctx.unknown("[refine] ", k, &REFINE_KEYS));
        }
    }
    let levels = match t.get("levels") {
        Some(Value::Integer(i)) if (0..=MAX_LEVELS as i64).contains(i) => *i as u32,
        Some(v) => return Err(ctx.err(format!("[refine] levels = {v}: must be a whole number in [0, {MAX_LEVELS}]"))),
        None => {
            return Err(ctx.err(format!("[refine]: missing levels (how many times an interval may be halved, 0 … {MAX_LEVELS})")))
        }
    };
    let on = match t.get("on") {
        None => {
            let mut on: Vec<OnRule> = DEFAULT_ON.iter().map(|c| OnRule::Column(c.to_string())).collect();
            if floquet {
                let (column, above) = DEFAULT_ON_FLOQUET;
                on.push(OnRule::Above { column: column.to_string(), above });
            }
            on
        }
        Some(Value::Array(a)) if !a.is_empty() => a.iter().map(|v| on_rule(ctx, v)).collect::<Result<Vec<_>, _>>()?,
        Some(v) => {
            return Err(ctx.err(format!(
                "[refine] on = {v}: must be a non-empty list of runs columns, e.g. [\"motion\", \"motion_n\"] or [{{ column = \"top_lyapunov\", above = 0.005 }}]"
            )))
        }
    };
    let dims = axes.iter().take(2).take_while(|a| a.range).count();
    let Some(first) = axes.first() else {
        return Err(ctx.err("[refine] needs a [grid] whose first axis is a range { from, to, n } or { from, to, step }"));
    };
    if dims == 0 {
        return Err(ctx.err(format!(
            "[refine]: the first [grid] axis, {}, is a list; refinement halves the intervals of the first one or two axes, so write them as ranges {{ from, to, n }} or {{ from, to, step }}",
            first.label
        )));
    }
    for a in &axes[..dims] {
        if a.len() < 2 {
            return Err(ctx.err(format!(
                "[refine]: the refined axis {} has one value; it needs at least two to have an interval",
                a.label
            )));
        }
        if let Some((n, _)) = a.columns.iter().find(|(n, _)| super::grid::is_run_axis(n)) {
            return Err(ctx.err(format!(
                "[refine]: {n} is a run setting, a whole number, so its intervals cannot be halved; put it after the refined axes"
            )));
        }
        // a refined point lies between two grid values: an integer parameter cannot
        let v = &a.columns[0].1;
        let between = v[0] + (v[1] - v[0]) / 2f64.powi(levels.max(1) as i32);
        let mut p = crate::model::Params::default();
        for (n, _) in &a.columns {
            if p.set(n, between).is_err() {
                return Err(ctx.err(format!(
                    "[refine]: {n} takes whole numbers only, so its intervals cannot be halved; refine a continuous parameter's axis (put {} after the refined ones)",
                    a.label
                )));
            }
        }
    }
    if let Some(a) = axes.iter().find(|a| a.columns.iter().any(|(n, _)| super::is_initial(n))) {
        return Err(ctx.err(format!(
            "[refine] with an initial-condition axis ({}): basin maps are labelled over the whole sweep and cannot be refined yet; drop [refine] or the x0_* axis",
            a.label
        )));
    }
    Ok(Refine { levels, on, dims })
}

fn on_rule(ctx: &Ctx, v: &Value) -> Result<OnRule, SpecError> {
    let runs = schema::table("runs").expect("the runs table is declared");
    let kind_of = |name: &str, key: &str| -> Result<Kind, SpecError> {
        if let Some((_, why)) = NOT_ON.iter().find(|(n, _)| *n == name) {
            return Err(ctx.err(format!("[refine] {key} = {name:?}: cannot mark a boundary ({why})")));
        }
        let allowed = runs.columns.iter().map(|c| c.name).filter(|n| !NOT_ON.iter().any(|(x, _)| x == n));
        match runs.column(name) {
            Some(c) => Ok(c.kind),
            None => Err(ctx.unknown(&format!("[refine] {key} "), name, &allowed.collect::<Vec<_>>())),
        }
    };
    match v {
        Value::String(s) => match kind_of(s, "on")? {
            Kind::Str | Kind::U32 | Kind::U64 | Kind::Bool => Ok(OnRule::Column(s.clone())),
            Kind::F64 => Err(ctx.err(format!(
                "[refine] on = {s:?}: a numeric column marks a boundary with a threshold: write {{ column = {s:?}, above = <value> }}"
            ))),
            Kind::ListF64 => Err(ctx.err(format!("[refine] on = {s:?}: a list column cannot be compared; name a string, integer or numeric column"))),
        },
        Value::Table(t) => {
            for k in t.keys() {
                if !["column", "above"].contains(&k.as_str()) {
                    return Err(ctx.unknown("[refine] on.", k, &["column", "above"]));
                }
            }
            let column = match t.get("column") {
                Some(Value::String(s)) => s.clone(),
                Some(v) => return Err(ctx.err(format!("[refine] on.column = {v}: must be a runs column name"))),
                None => return Err(ctx.err("[refine] on: a table needs column and above, e.g. { column = \"top_lyapunov\", above = 0.005 }")),
            };
            if kind_of(&column, "on.column")? != Kind::F64 {
                return Err(ctx.err(format!(
                    "[refine] on.column = {column:?}: a threshold needs a numeric column; name a string or integer column without one: \"{column}\""
                )));
            }
            let above = match t.get("above") {
                Some(x) => ctx.number("[refine] on.above", x)?,
                None => return Err(ctx.err(format!("[refine] on: {{ column = {column:?} }} needs above = <threshold>"))),
            };
            Ok(OnRule::Above { column, above })
        }
        other => Err(ctx.err(format!(
            "[refine] on: {other} must be a column name (\"motion\") or a threshold {{ column = \"top_lyapunov\", above = 0.005 }}"
        ))),
    }
}
