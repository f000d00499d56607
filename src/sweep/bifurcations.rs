//! `bifurcations.parquet`: the transitions of a whole run, derived from its
//! runs rows alone when it is compacted or merged. The lines are the runs of the first
//! axis at each value of the other axes and each direction, with every point a
//! refinement added; [`crate::observe::transitions`] finds and types the transitions
//! of each line, and the up and down sweeps of a line are compared for their parting.
//! A pure function of the stored rows and the spec's axes: `verify` derives it again
//! and compares it with the stored table.

use crate::observe::regime::Motion;
use crate::observe::transitions::{find, parting, Kind, Sample, Walk};
use crate::store::dir::ResultsDir;
use crate::store::schema::bifurcations;
use crate::store::view::View;
use crate::store::{read_batches, write_parquet, Columns, StoreError};
use arrow_array::cast::AsArray;
use arrow_array::{Array, Float64Array, RecordBatch};
use std::collections::BTreeMap;
use std::path::Path;

use crate::spec::{initial_index, Spec};

/// The response compared for jumps and for the parting of up and down sweeps.
pub const RESPONSE: &str = "rms_xh";

/// The key of a line: the other axes' values (bit patterns, for an exact order) and the
/// direction (0 none, 1 up, 2 down).
type LineKey = (Vec<u64>, u8);

/// One line: the other axes' values and its points.
struct Line {
    at: Vec<f64>,
    points: Vec<Sample>,
}

fn motion_of(s: &str) -> Motion {
    match s {
        "periodic" => Motion::Periodic,
        "quasi_periodic" => Motion::QuasiPeriodic,
        "chaotic" => Motion::Chaotic,
        "stopped" => Motion::Stopped,
        _ => Motion::Unresolved,
    }
}

/// Orders f64 keys by value (negative before positive) through their bit patterns.
fn order_bits(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// The axes' first parameter names (the value a point has on each axis).
fn axis_names(spec: &Spec) -> Vec<String> {
    spec.axes.iter().map(|a| a.columns[0].0.clone()).collect()
}

/// Reads the lines of a runs table.
fn read_lines(spec: &Spec, runs: &Path) -> Result<BTreeMap<LineKey, Line>, StoreError> {
    let names = axis_names(spec);
    let mut lines: BTreeMap<LineKey, Line> = BTreeMap::new();
    let e = |m: String| StoreError::at(runs, m);
    for b in read_batches(runs, 8192)? {
        let b: RecordBatch = b?;
        let v = View::runs(&b);
        let f64s = |n: &str| v.f64(n).map_err(e);
        let strs = |n: &str| v.str(n).map_err(e);
        let u32s = |n: &str| v.u32(n).map_err(e);
        let list = |n: &str| v.list(n).map_err(e);
        let ids = v.u64("job_id").map_err(e)?;
        let initial = list("initial_state")?;
        let value = |name: &str, i: usize| -> Result<f64, StoreError> {
            match initial_index(name) {
                Some(k) => Ok(initial.value(i).as_primitive::<arrow_array::types::Float64Type>().value(k)),
                None => Ok(f64s(name)?.value(i)),
            }
        };
        let (status, motion, direction) = (strs("status")?, strs("motion")?, strs("direction")?);
        let (period, groups, level) = (u32s("motion_n")?, u32s("motion_groups")?, u32s("level")?);
        let (lambda, response, mtol, ltol) = (f64s("top_lyapunov")?, f64s(RESPONSE)?, f64s("motion_tol")?, f64s("lyapunov_tol")?);
        let (spreads, fre, fim) = (list("poincare_spreads")?, list("floquet_re")?, list("floquet_im")?);
        let (settled, forcing, wear) = (strs("settled")?, u32s("forcing_period")?, f64s("wear_initial_max_um")?);
        let ferr = f64s("floquet_err")?;
        let built_on_system_i = spec.system != crate::job::System::I;
        let floats = |l: &arrow_array::ListArray, i: usize| View::list_values(l, i);
        let opt = |a: &Float64Array, i: usize| a.is_valid(i).then(|| a.value(i));
        for i in 0..b.num_rows() {
            let x = value(&names[0], i)?;
            let at: Vec<f64> = names[1..].iter().map(|n| value(n, i)).collect::<Result<_, _>>()?;
            let dir = match direction.is_valid(i).then(|| direction.value(i)) {
                Some("up") => 1,
                Some("down") => 2,
                _ => 0,
            };
            let floquet = match (floats(fre, i), floats(fim, i)) {
                (Some(re), Some(im)) => Some(re.into_iter().zip(im).collect()),
                _ => None,
            };
            let sample = Sample {
                x,
                job: ids.value(i),
                level: level.value(i),
                status: status.value(i).to_string(),
                motion: motion_of(motion.value(i)),
                period: period.is_valid(i).then(|| period.value(i)),
                groups: groups.is_valid(i).then(|| groups.value(i)),
                lambda: opt(lambda, i),
                spreads: floats(spreads, i).unwrap_or_default(),
                floquet,
                floquet_err: opt(ferr, i),
                response: opt(response, i),
                motion_tol: mtol.value(i),
                lyapunov_tol: ltol.value(i),
                settled: settled.is_valid(i).then(|| settled.value(i) == "yes"),
                system_i: opt(wear, i).filter(|_| built_on_system_i),
                forcing_period: forcing.is_valid(i).then(|| forcing.value(i)),
                seeded: match dir {
                    1 => Some(Walk::Up),
                    2 => Some(Walk::Down),
                    _ => None,
                },
            };
            let key = (at.iter().map(|&v| order_bits(v)).collect(), dir);
            lines.entry(key).or_insert_with(|| Line { at: at.clone(), points: Vec::new() }).points.push(sample);
        }
    }
    for l in lines.values_mut() {
        l.points.sort_by(|p, q| p.x.total_cmp(&q.x).then(p.job.cmp(&q.job)));
    }
    Ok(lines)
}

/// The rows of `bifurcations.parquet` for the runs table `runs` of `spec`: line by line
/// (other axes' values in increasing order, then none / up / down / both), each line's
/// transitions by increasing `a`. A basin map (first axis an initial condition) has no
/// parameter line and no rows.
pub fn derive(spec: &Spec, runs: &Path) -> Result<Columns, StoreError> {
    let mut t = Columns::new(bifurcations());
    let names = axis_names(spec);
    // no axis (a single point) or a basin map: no parameter line, no rows
    if names.first().is_none_or(|n| initial_index(n).is_some()) || !runs.exists() {
        return Ok(t);
    }
    let lines = read_lines(spec, runs)?;
    let at_text = |at: &[f64]| {
        names[1..]
            .iter()
            .zip(at)
            .map(|(n, v)| format!("{n} = {}", crate::store::schema::fmt_value(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let err = |e: crate::store::SchemaError| StoreError::at(runs, e);
    let row = |t: &mut Columns,
               at: &[f64],
               dir: Option<&str>,
               a: &Sample,
               b: &Sample,
               kind: Kind,
               reason: &str,
               mu: Option<(f64, f64)>| {
        t.str("axis", Some(&names[0]))?;
        t.str("at", Some(&at_text(at)))?;
        t.list("at_values", Some(at.to_vec()))?;
        t.str("direction", dir)?;
        t.f64("a", Some(a.x))?;
        t.f64("b", Some(b.x))?;
        t.f64("width", Some(b.x - a.x))?;
        t.f64("located", Some(0.5 * (a.x + b.x)))?;
        t.u32("level", Some(a.level.max(b.level)))?;
        t.str("kind", Some(kind.as_str()))?;
        t.str("reason", Some(reason))?;
        t.str("side_a", Some(&a.describe()))?;
        t.str("side_b", Some(&b.describe()))?;
        t.u64("job_a", a.job)?;
        t.u64("job_b", b.job)?;
        t.f64("lambda_a", a.lambda)?;
        t.f64("lambda_b", b.lambda)?;
        t.f64("multiplier_re", mu.map(|m| m.0))?;
        t.f64("multiplier_im", mu.map(|m| m.1))?;
        t.f64("response_a", a.response)?;
        t.f64("response_b", b.response)?;
        t.end_row()
    };
    for (key, line) in &lines {
        let dir = match key.1 {
            1 => Some("up"),
            2 => Some("down"),
            _ => None,
        };
        for tr in find(&line.points) {
            let (a, b) = (&line.points[tr.a], &line.points[tr.b]);
            row(&mut t, &line.at, dir, a, b, tr.kind, &tr.reason, tr.multiplier).map_err(err)?;
        }
        // after a line's down sweep: where its up and down sweeps part
        if key.1 == 2 {
            if let Some(up) = lines.get(&(key.0.clone(), 1)) {
                for (i, j, reason) in parting(&up.points, &line.points) {
                    let (a, b) = (&up.points[i], &up.points[j]);
                    row(&mut t, &line.at, Some("both"), a, b, Kind::Fold, &reason, None).map_err(err)?;
                }
            }
        }
    }
    Ok(t)
}

/// Writes `dir`'s `bifurcations.parquet` from its runs table (an empty table when no
/// line has a transition), with `meta` (the tables' metadata); nothing without a runs
/// table.
pub(super) fn write(spec: &Spec, dir: &ResultsDir, meta: &[(String, String)]) -> Result<(), StoreError> {
    if !dir.runs().exists() {
        return Ok(());
    }
    let path = dir.table(crate::store::rows::DERIVED);
    let batch = derive(spec, &dir.runs())?.batch().map_err(|e| StoreError::at(&path, e))?;
    let mut m = meta.to_vec();
    m.push(("table".into(), crate::store::rows::DERIVED.into()));
    write_parquet(&path, &batch, &m)
}
