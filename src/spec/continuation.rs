//! The `[continue]` table of a spec: after its run, a job follows the periodic orbit it
//! ended on in one parameter (pseudo-arclength continuation by shooting, stable and
//! unstable, special points located), and with `switch` onto the doubled branches at
//! its period doublings.

use super::{Axis, Ctx, SpecError};
use crate::integrate::continuation::{Settings, Special};
use crate::integrate::shooting::Newton;
use crate::job::branch::{Continuation, TwoParameter};
use crate::job::System;
use crate::model::{Params, RunSettings};
use toml::{Table, Value};

/// The keys of `[continue]`.
pub const CONTINUE_KEYS: [&str; 15] = [
    "parameter",
    "range",
    "direction",
    "from",
    "ds",
    "ds_min",
    "ds_max",
    "max_points",
    "tol",
    "max_iter",
    "locate_tol",
    "segments",
    "switch",
    "switch_delta",
    "curve",
];

/// The keys of `[continue.curve]`.
pub const CURVE_KEYS: [&str; 6] = ["parameter", "range", "dp", "dp_min", "margin", "kinds"];

/// The most levels of doubled branches `switch` may ask for.
pub const MAX_SWITCH: u32 = 4;

/// Which jobs start a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContinueFrom {
    /// every job of the grid
    EveryJob,
    /// the last job of each `seed_from_previous` chain (a seeded sweep onto a branch,
    /// continued from where it ends)
    ChainEnd,
}

/// A validated `[continue]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinueSpec {
    /// which jobs start a branch
    pub from: ContinueFrom,
    /// what each of them follows, and how
    pub job: Continuation,
}

fn number(ctx: &Ctx, t: &Table, key: &str) -> Result<Option<f64>, SpecError> {
    t.get(key).map(|v| ctx.number(&format!("[continue] {key}"), v)).transpose()
}

fn positive(ctx: &Ctx, t: &Table, key: &str, default: f64) -> Result<f64, SpecError> {
    match number(ctx, t, key)? {
        None => Ok(default),
        Some(x) if x > 0.0 => Ok(x),
        Some(x) => Err(ctx.err(format!("[continue] {key} = {x}: must be positive"))),
    }
}

fn count(ctx: &Ctx, t: &Table, key: &str, default: u64, max: u64) -> Result<u64, SpecError> {
    match t.get(key) {
        None => Ok(default),
        Some(Value::Integer(i)) if *i >= 1 && (*i as u64) <= max => Ok(*i as u64),
        Some(v) => Err(ctx.err(format!("[continue] {key} = {v}: must be an integer from 1 to {max}"))),
    }
}

fn choice<'a>(ctx: &Ctx, t: &'a Table, key: &str, allowed: &[&'a str]) -> Result<&'a str, SpecError> {
    match t.get(key) {
        None => Ok(allowed[0]),
        Some(Value::String(s)) if allowed.contains(&s.as_str()) => Ok(s.as_str()),
        Some(v) => Err(ctx.err(format!("[continue] {key} = {v}: must be one of {}", allowed.join(", ")))),
    }
}

/// Parses and checks `[continue]` against the rest of the spec: a System II spec without
/// `[refine]` or `[system_i]`, the parameter one of the model's (not swept by an axis
/// that would move it between a job's branches), the range and steps ordered.
#[allow(clippy::too_many_arguments)]
pub(super) fn parse_continue(
    ctx: &Ctx,
    t: &Table,
    system: System,
    axes: &[Axis],
    params: &Params,
    seed_from_previous: bool,
    refine: bool,
    system_i: bool,
) -> Result<ContinueSpec, SpecError> {
    for k in t.keys() {
        if !CONTINUE_KEYS.contains(&k.as_str()) {
            return Err(ctx.unknown("[continue] ", k, &CONTINUE_KEYS));
        }
    }
    if system != System::II {
        return Err(ctx.err(format!(
            "[continue] follows System II's periodic orbits: set system = \"II\" (this spec runs System {})",
            system.as_str()
        )));
    }
    if refine {
        return Err(ctx.err("[continue] and [refine] cannot be combined: a branch locates its own special points; remove one"));
    }
    if system_i {
        return Err(ctx.err(
            "[continue] and [system_i] cannot be combined: System I's reference point would have to follow the parameter; remove [system_i] (every point then runs its own System I)",
        ));
    }
    let parameter = match t.get("parameter") {
        Some(Value::String(s)) if Params::NAMES.contains(&s.as_str()) => s.clone(),
        Some(Value::String(s)) if RunSettings::NAMES.contains(&s.as_str()) => {
            return Err(ctx.err(format!("[continue] parameter = \"{s}\" is a run setting; a branch follows a model parameter")))
        }
        Some(Value::String(s)) => return Err(ctx.unknown("[continue] parameter = ", s, Params::NAMES)),
        Some(v) => {
            return Err(ctx.err(format!("[continue] parameter = {v}: must be a parameter name (a string, e.g. \"Omega\")")))
        }
        None => return Err(ctx.err("[continue] needs parameter = \"<name>\" (the parameter the branch follows, e.g. \"Omega\")")),
    };
    let (p_min, p_max) = match t.get("range") {
        Some(Value::Array(a)) if a.len() == 2 => {
            let lo = ctx.number("[continue] range[0]", &a[0])?;
            let hi = ctx.number("[continue] range[1]", &a[1])?;
            if lo >= hi {
                return Err(ctx.err(format!("[continue] range = [{lo}, {hi}]: the first value must be below the second")));
            }
            (lo, hi)
        }
        Some(v) => return Err(ctx.err(format!("[continue] range = {v}: must be [low, high]"))),
        None => return Err(ctx.err("[continue] needs range = [low, high]: the branch ends where the parameter leaves it")),
    };
    let swept = axes.iter().any(|a| a.columns.iter().any(|(n, _)| *n == parameter));
    if !swept {
        let p0 = params.get(&parameter).expect("a name of Params");
        if !(p_min..=p_max).contains(&p0) {
            return Err(ctx.err(format!(
                "[continue] range = [{p_min}, {p_max}] does not hold the start, {parameter} = {p0} (the spec's value)"
            )));
        }
    }
    let from = match choice(ctx, t, "from", &["every_job", "chain_end"])? {
        "every_job" => ContinueFrom::EveryJob,
        _ if !seed_from_previous => {
            return Err(ctx.err(
                "[continue] from = \"chain_end\" continues the last job of each seed_from_previous chain: set [run] seed_from_previous = true",
            ))
        }
        _ => ContinueFrom::ChainEnd,
    };
    let sign = if choice(ctx, t, "direction", &["up", "down"])? == "up" { 1.0 } else { -1.0 };
    let width = p_max - p_min;
    let ds = positive(ctx, t, "ds", width / 100.0)?;
    let ds_min = positive(ctx, t, "ds_min", ds / 1024.0)?;
    let ds_max = positive(ctx, t, "ds_max", (10.0 * ds).min(width))?;
    if !(ds_min <= ds && ds <= ds_max) {
        return Err(ctx.err(format!("[continue] ds_min = {ds_min}, ds = {ds}, ds_max = {ds_max}: must be ds_min ≤ ds ≤ ds_max")));
    }
    let tol = positive(ctx, t, "tol", 1e-10)?;
    let locate_tol = positive(ctx, t, "locate_tol", 1e-8)?;
    if locate_tol > 1e-7 * width.max(1.0) {
        return Err(ctx.err(format!(
            "[continue] locate_tol = {locate_tol}: special points are located to at most 1e-7 of the parameter (times the range's width when it is over 1)"
        )));
    }
    let max_iter = count(ctx, t, "max_iter", 12, 100)? as u32;
    let max_points = count(ctx, t, "max_points", 500, 100_000)? as usize;
    let segments = count(ctx, t, "segments", 1, 4096)?;
    let switch = match t.get("switch") {
        None => 0,
        Some(Value::Integer(i)) if (0..=i64::from(MAX_SWITCH)).contains(i) => *i as u32,
        Some(v) => {
            return Err(ctx.err(format!("[continue] switch = {v}: the levels of doubled branches to follow, 0 to {MAX_SWITCH}")))
        }
    };
    let switch_delta = positive(ctx, t, "switch_delta", ds)?;
    let curve = match t.get("curve") {
        None => None,
        Some(Value::Table(c)) => Some(parse_curve(ctx, c, &parameter, axes, params, ds)?),
        Some(v) => return Err(ctx.err(format!("[continue] curve = {v}: must be a table, [continue.curve]"))),
    };
    let settings =
        Settings { p_min, p_max, ds, ds_min, ds_max, max_points, newton: Newton { tol, max_iter }, locate_tol, stop_at: None };
    Ok(ContinueSpec { from, job: Continuation { parameter, settings, sign, segments, switch, switch_delta, curve } })
}

/// Parses `[continue.curve]`: the second parameter (a model parameter other than the
/// branch's), its range holding the start, the steps, the slices' margin and the kinds.
fn parse_curve(ctx: &Ctx, t: &Table, first: &str, axes: &[Axis], params: &Params, ds: f64) -> Result<TwoParameter, SpecError> {
    for k in t.keys() {
        if !CURVE_KEYS.contains(&k.as_str()) {
            return Err(ctx.unknown("[continue.curve] ", k, &CURVE_KEYS));
        }
    }
    let parameter = match t.get("parameter") {
        Some(Value::String(s)) if s == first => {
            return Err(ctx.err(format!(
                "[continue.curve] parameter = \"{s}\" is the branch's own: a curve follows a special point in a second parameter"
            )))
        }
        Some(Value::String(s)) if Params::NAMES.contains(&s.as_str()) => s.clone(),
        Some(Value::String(s)) => return Err(ctx.unknown("[continue.curve] parameter = ", s, Params::NAMES)),
        Some(v) => {
            return Err(ctx.err(format!("[continue.curve] parameter = {v}: must be a parameter name (a string, e.g. \"D\")")))
        }
        None => return Err(ctx.err("[continue.curve] needs parameter = \"<name>\" (the second parameter, e.g. \"D\")")),
    };
    let range = match t.get("range") {
        Some(Value::Array(a)) if a.len() == 2 => {
            let lo = ctx.number("[continue.curve] range[0]", &a[0])?;
            let hi = ctx.number("[continue.curve] range[1]", &a[1])?;
            if lo >= hi {
                return Err(ctx.err(format!("[continue.curve] range = [{lo}, {hi}]: the first value must be below the second")));
            }
            (lo, hi)
        }
        Some(v) => return Err(ctx.err(format!("[continue.curve] range = {v}: must be [low, high]"))),
        None => {
            return Err(ctx.err("[continue.curve] needs range = [low, high]: each curve runs from the job's value to both ends"))
        }
    };
    if axes.iter().any(|a| a.columns.iter().any(|(n, _)| *n == parameter)) {
        return Err(ctx.err(format!(
            "[continue.curve] parameter = \"{parameter}\" is swept by the grid: a curve moves it itself; sweep another parameter or none"
        )));
    }
    let p2 = params.get(&parameter).expect("a name of Params");
    if !(range.0..=range.1).contains(&p2) {
        return Err(ctx.err(format!(
            "[continue.curve] range = [{}, {}] does not hold the start, {parameter} = {p2} (the spec's value)",
            range.0, range.1
        )));
    }
    let num = |key: &str, default: f64| -> Result<f64, SpecError> {
        match t.get(key).map(|v| ctx.number(&format!("[continue.curve] {key}"), v)).transpose()? {
            None => Ok(default),
            Some(x) if x > 0.0 => Ok(x),
            Some(x) => Err(ctx.err(format!("[continue.curve] {key} = {x}: must be positive"))),
        }
    };
    let width = range.1 - range.0;
    let dp = num("dp", width / 10.0)?;
    let dp_min = num("dp_min", dp / 64.0)?;
    if dp_min > dp {
        return Err(ctx.err(format!("[continue.curve] dp_min = {dp_min}, dp = {dp}: must be dp_min ≤ dp")));
    }
    let margin = num("margin", ds / 5.0)?;
    let kinds = match t.get("kinds") {
        None => vec![Special::Fold, Special::PeriodDoubling],
        Some(Value::Array(a)) if !a.is_empty() => {
            let mut kinds = Vec::new();
            for v in a {
                match v.as_str() {
                    Some("fold") => kinds.push(Special::Fold),
                    Some("period_doubling") => kinds.push(Special::PeriodDoubling),
                    _ => {
                        return Err(ctx.err(format!(
                            "[continue.curve] kinds = {}: each must be \"fold\" or \"period_doubling\"",
                            Value::Array(a.clone())
                        )))
                    }
                }
            }
            kinds
        }
        Some(v) => return Err(ctx.err(format!("[continue.curve] kinds = {v}: must be a list of \"fold\", \"period_doubling\""))),
    };
    Ok(TwoParameter { parameter, range, dp, dp_min, margin, kinds })
}
