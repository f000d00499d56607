//! The `[grid]` table of a spec: its axes (lists, ranges, `zeta`, the `x0_*` initial
//! state entries, `[grid.zip]` groups), read into [`Axis`] values in file order.

use super::{Ctx, SpecError};
use crate::model::{Params, RunSettings, STATE_NAMES};
use toml::{Table, Value};

/// The damping axis of the paper's Figs. 19–22: sets all five ratios together.
pub const ZETA_AXIS: &str = "zeta";

pub(super) const ZETA_NAMES: [&str; 5] = ["zeta_h", "zeta_1", "zeta_2", "zeta_p", "zeta_g"];

/// One swept axis: one or more parameter names that take the axis's i-th values together
/// (one name; `zeta`'s five; or a `[grid.zip]` group).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// the label users wrote (`Omega`, `zeta`, `D+mu_m` for a zip group)
    pub label: String,
    /// (parameter name, values), all of the same length
    pub columns: Vec<(String, Vec<f64>)>,
    /// written as a range (`{ from, to, n }` or `step`), not a list: `[refine]` may
    /// halve its intervals
    pub range: bool,
}

impl Axis {
    /// Number of values.
    pub fn len(&self) -> usize {
        self.columns[0].1.len()
    }
    /// Whether it has no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

pub(super) fn axis_values(ctx: &Ctx, key: &str, v: &Value) -> Result<Vec<f64>, SpecError> {
    let vals = match v {
        Value::Array(a) => a.iter().map(|x| ctx.number(key, x)).collect::<Result<Vec<_>, _>>()?,
        Value::Table(t) => {
            for k in t.keys() {
                if !["from", "to", "step", "n"].contains(&k.as_str()) {
                    return Err(ctx.unknown(&format!("{key}."), k, &["from", "to", "step", "n"]));
                }
            }
            let get = |k: &str| -> Result<f64, SpecError> {
                let x = t
                    .get(k)
                    .ok_or_else(|| ctx.err(format!("{key}: missing {k} (write {{ from, to, step }} or {{ from, to, n }})")))?;
                ctx.number(&format!("{key}.{k}"), x)
            };
            let (from, to) = (get("from")?, get("to")?);
            match (t.get("step"), t.get("n")) {
                (Some(_), Some(_)) => return Err(ctx.err(format!("{key}: give step or n, not both"))),
                (Some(_), None) => {
                    let step = get("step")?;
                    if step == 0.0 || (to - from) * step < 0.0 {
                        return Err(ctx.err(format!("{key}.step = {step}: must be non-zero and point from {from} to {to}")));
                    }
                    let n = ((to - from) / step + 1e-9).floor() as u64 + 1;
                    if n > 10_000_000 {
                        return Err(ctx.err(format!("{key}: {n} values; at most 10^7 per axis")));
                    }
                    (0..n).map(|i| tidy(from + i as f64 * step)).collect()
                }
                (None, Some(nv)) => {
                    let n = match nv {
                        Value::Integer(i) if *i >= 1 && *i <= 10_000_000 => *i as u64,
                        _ => return Err(ctx.err(format!("{key}.n = {nv}: must be a whole number in [1, 10^7]"))),
                    };
                    if n == 1 {
                        vec![from]
                    } else {
                        (0..n).map(|i| tidy(from + (to - from) * i as f64 / (n - 1) as f64)).collect()
                    }
                }
                (None, None) => return Err(ctx.err(format!("{key}: missing step or n"))),
            }
        }
        other => {
            return Err(ctx.err(format!("{key} = {other}: must be a list of numbers or {{ from, to, step }} / {{ from, to, n }}")))
        }
    };
    if vals.is_empty() {
        return Err(ctx.err(format!("{key}: empty axis; give at least one value")));
    }
    Ok(vals)
}

/// Rounds a generated grid value to 12 significant digits so that 0.02 + 3·0.01 is 0.05.
pub fn tidy(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// The prefix of the initial-condition axes: `x0_xh` sets the start value of state entry
/// `xh` (any of [`STATE_NAMES`]; the others keep section 6's initial state).
pub const INITIAL_PREFIX: &str = "x0_";

/// The state index an initial-condition axis name (`x0_xh`) sets, if it is one.
pub fn initial_index(name: &str) -> Option<usize> {
    let coord = name.strip_prefix(INITIAL_PREFIX)?;
    STATE_NAMES.iter().position(|&s| s == coord)
}

pub(super) fn is_initial(name: &str) -> bool {
    initial_index(name).is_some()
}

/// The run settings a `[grid]` axis may sweep: each is checked on its own, so every
/// value is valid whatever the others are (a check on the transient or the record:
/// does the verdict change with them?). The step, the tables' bins, System III's
/// rounds and the classifier's tolerances are checked together with other fields, or
/// read across the whole sweep (the basin map's motion_tol), and stay in `[run]`.
pub const RUN_AXES: [&str; 6] = ["transient", "record", "sample_period", "settle_extend", "lyapunov_seed", "floquet_periods"];

/// Whether an axis name is a run setting ([`RUN_AXES`]).
pub fn is_run_axis(name: &str) -> bool {
    RUN_AXES.contains(&name)
}

pub(super) fn axis_names(ctx: &Ctx, key: &str, section: &str) -> Result<Vec<String>, SpecError> {
    if key == ZETA_AXIS {
        return Ok(ZETA_NAMES.iter().map(|s| s.to_string()).collect());
    }
    if Params::NAMES.contains(&key) || is_initial(key) || is_run_axis(key) {
        return Ok(vec![key.to_string()]);
    }
    if RunSettings::NAMES.contains(&key) {
        return Err(ctx.err(format!(
            "{section}{key}: this run setting is checked together with other fields or read across the sweep, so it cannot be an axis; the run settings an axis may sweep: {}",
            RUN_AXES.join(", ")
        )));
    }
    let initial: Vec<String> = STATE_NAMES.iter().map(|s| format!("{INITIAL_PREFIX}{s}")).collect();
    let mut allowed: Vec<&str> = Params::NAMES.to_vec();
    allowed.push(ZETA_AXIS);
    allowed.extend(RUN_AXES);
    allowed.extend(initial.iter().map(|s| s.as_str()));
    Err(ctx.unknown(section, key, &allowed))
}

/// Every value of an axis must be settable (a whole number for an integer parameter), so
/// that expanding a job can never fail.
pub(super) fn check_settable(ctx: &Ctx, section: &str, names: &[String], vals: &[f64]) -> Result<(), SpecError> {
    let mut p = Params::default();
    let mut r = RunSettings::default();
    for n in names.iter().filter(|n| !is_initial(n)) {
        for &v in vals {
            let set = if is_run_axis(n) { r.set(n, v) } else { p.set(n, v) };
            set.map_err(|e| ctx.err(format!("{section}{e}")))?;
        }
    }
    Ok(())
}

pub(super) fn parse_grid(ctx: &Ctx, grid: &Table, params: &Table, run: &Table) -> Result<Vec<Axis>, SpecError> {
    let mut axes = Vec::new();
    let mut zip: Option<&Table> = None;
    for (k, v) in grid {
        if k == "zip" {
            zip = Some(v.as_table().ok_or_else(|| ctx.err("[grid] zip must be a table [grid.zip]"))?);
            continue;
        }
        let names = axis_names(ctx, k, "[grid] ")?;
        let vals = axis_values(ctx, &format!("[grid] {k}"), v)?;
        check_settable(ctx, "[grid] ", &names, &vals)?;
        let range = v.is_table();
        axes.push(Axis { label: k.clone(), columns: names.into_iter().map(|n| (n, vals.clone())).collect(), range });
    }
    if let Some(z) = zip {
        let mut cols = Vec::new();
        let mut labels = Vec::new();
        let mut len = None;
        for (k, v) in z {
            let names = axis_names(ctx, k, "[grid.zip] ")?;
            let vals = axis_values(ctx, &format!("[grid.zip] {k}"), v)?;
            check_settable(ctx, "[grid.zip] ", &names, &vals)?;
            match len {
                None => len = Some((k.clone(), vals.len())),
                Some((ref k0, n)) if n != vals.len() => {
                    return Err(ctx.err(format!(
                        "[grid.zip]: axes advance together and need equal lengths: {k0} has {n} values, {k} has {}",
                        vals.len()
                    )))
                }
                _ => {}
            }
            labels.push(k.clone());
            cols.extend(names.into_iter().map(|n| (n, vals.clone())));
        }
        if !cols.is_empty() {
            axes.push(Axis { label: labels.join("+"), columns: cols, range: false });
        }
    }
    // An axis must not also be fixed, nor be swept twice.
    let mut seen: Vec<&str> = Vec::new();
    for a in &axes {
        for (n, _) in &a.columns {
            if params.contains_key(n.as_str()) {
                return Err(ctx.err(format!("{n} is both fixed in [params] and swept in [grid]; keep one")));
            }
            if run.contains_key(n.as_str()) {
                return Err(ctx.err(format!("{n} is both set in [run] and swept in [grid]; keep one")));
            }
            if seen.contains(&n.as_str()) {
                return Err(ctx.err(format!("{n} is swept by two axes; keep one")));
            }
            seen.push(n);
        }
    }
    Ok(axes)
}
