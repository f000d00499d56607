//! `branches.parquet` read back: each row through its declared schema into the
//! continuation's own types, so that the directory check, `verify`'s re-derivation,
//! `inspect` and `plot` read one thing.

use super::view::View;
use crate::integrate::continuation::{Point, Special};
use crate::integrate::shooting::{Shooting, Switches};
use crate::model::N_STATE;
use arrow_array::{Array, RecordBatch};

/// One stored row of `branches.parquet`.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchRow {
    /// the job
    pub job_id: u64,
    /// the branch of the job
    pub branch: u32,
    /// the point's index along it (`None`: a failed branch's one row)
    pub index: Option<u32>,
    /// a switched branch's origin (branch, point)
    pub parent: Option<(u32, u32)>,
    /// the parameter followed
    pub parameter: String,
    /// the shooting (`None` when the branch could not be set up)
    pub shooting: Option<Shooting>,
    /// the point (`None` on a failed branch's row)
    pub point: Option<Point>,
    /// why the branch ended (its last row)
    pub end: Option<String>,
    /// the parameter's value
    pub p: f64,
}

/// A `special` column value as its kind.
pub fn special(s: &str) -> Option<Special> {
    [
        Special::Start,
        Special::Fold,
        Special::BranchPoint,
        Special::PeriodDoubling,
        Special::NeimarkSacker,
        Special::Grazing,
        Special::End,
    ]
    .into_iter()
    .find(|k| k.as_str() == s)
}

/// The rows of a `branches` batch, in file order; `Err` names the first row that does not
/// hold a point (a missing value where the schema's meaning needs one).
pub fn read(batch: &RecordBatch) -> Result<Vec<BranchRow>, String> {
    let v = View::new("branches", batch);
    let (job, branch, index) = (v.u64("job_id")?, v.u32("branch")?, v.u32("point")?);
    let (pb, pp) = (v.u32("parent_branch")?, v.u32("parent_point")?);
    let (parameter, p, status, sp) = (v.str("parameter")?, v.f64("p")?, v.str("status")?, v.str("special")?);
    let (p_err, periods, segments, n0) = (v.f64("p_err")?, v.u32("periods")?, v.u32("segments")?, v.u64("section_period")?);
    let (mu_re, mu_im, response) = (v.list("mu_re")?, v.list("mu_im")?, v.f64("response")?);
    let (switches, gap, outcome) = (v.u32("switches")?, v.f64("gap_min")?, v.f64("wear_initial_max_um")?);
    let (iterations, residual, ds, s, base) =
        (v.u32("iterations")?, v.f64("residual")?, v.f64("ds")?, v.f64("s")?, v.u32("base")?);
    let (end, xs, tangent) = (v.str("end")?, v.list("xs")?, v.list("tangent")?);
    let state: Vec<_> = crate::store::rows::state_columns().iter().map(|n| v.f64(n)).collect::<Result<_, _>>()?;
    let opt_u32 = |a: &arrow_array::UInt32Array, i: usize| (!a.is_null(i)).then(|| a.value(i));
    let opt_f64 = |a: &arrow_array::Float64Array, i: usize| (!a.is_null(i)).then(|| a.value(i));
    let mut out = Vec::with_capacity(batch.num_rows());
    for i in 0..batch.num_rows() {
        let at = || format!("job {} branch {} row {i}", job.value(i), branch.value(i));
        let shooting = match (opt_u32(periods, i), opt_u32(segments, i)) {
            (Some(p), Some(m)) => {
                Some(Shooting::new(n0.value(i), u64::from(p), u64::from(m)).map_err(|e| format!("{}: {e}", at()))?)
            }
            _ => None,
        };
        let point = if status.is_null(i) || status.value(i) != "ok" {
            None
        } else {
            let need = |x: Option<f64>, what: &str| x.ok_or_else(|| format!("{}: an ok point without {what}", at()));
            let xs_v = View::list_values(xs, i).ok_or_else(|| format!("{}: an ok point without xs", at()))?;
            if xs_v.is_empty() || xs_v.len() % N_STATE != 0 {
                return Err(format!("{}: xs holds {} values, not a multiple of {N_STATE}", at(), xs_v.len()));
            }
            let xs_s: Vec<crate::model::State> = xs_v.chunks(N_STATE).map(|c| std::array::from_fn(|k| c[k])).collect();
            let x: crate::model::State = std::array::from_fn(|k| state[k].value(i));
            let re = View::list_values(mu_re, i).unwrap_or_default();
            let im = View::list_values(mu_im, i).unwrap_or_default();
            if re.len() != im.len() {
                return Err(format!("{}: mu_re and mu_im differ in length", at()));
            }
            let kind = if sp.is_null(i) {
                None
            } else {
                Some(special(sp.value(i)).ok_or_else(|| format!("{}: special = {:?} is no kind", at(), sp.value(i)))?)
            };
            Some(Point {
                p: p.value(i),
                x,
                xs: xs_s,
                multipliers: re.into_iter().zip(im).collect(),
                response: need(opt_f64(response, i), "response")?,
                switches: opt_u32(switches, i)
                    .map(|c| Switches { count: u64::from(c), nearest: opt_f64(gap, i).unwrap_or(f64::NAN) }),
                outcome: opt_f64(outcome, i),
                special: kind,
                p_err: opt_f64(p_err, i),
                iterations: opt_u32(iterations, i).ok_or_else(|| format!("{}: an ok point without iterations", at()))?,
                residual: need(opt_f64(residual, i), "residual")?,
                ds: need(opt_f64(ds, i), "ds")?,
                base: opt_u32(base, i).map(|b| b as usize),
                s: need(opt_f64(s, i), "s")?,
                tangent: View::list_values(tangent, i),
            })
        };
        out.push(BranchRow {
            job_id: job.value(i),
            branch: branch.value(i),
            index: opt_u32(index, i),
            parent: opt_u32(pb, i).zip(opt_u32(pp, i)),
            parameter: if parameter.is_null(i) { String::new() } else { parameter.value(i).to_string() },
            shooting,
            point,
            end: (!end.is_null(i)).then(|| end.value(i).to_string()),
            p: p.value(i),
        });
    }
    Ok(out)
}

/// Whether two points are the same bits in everything one corrector makes (the state,
/// parameter, multipliers, response, switches, outcome, iterations, residual and, when
/// both hold one, the tangent); `Err` names the first that differs.
pub fn same_bits(stored: &Point, again: &Point) -> Result<(), String> {
    let b = |x: f64| x.to_bits();
    let eq = |a: &[f64], c: &[f64]| a.len() == c.len() && a.iter().zip(c).all(|(x, y)| x.to_bits() == y.to_bits());
    let flat = |p: &Point| p.xs.iter().flatten().copied().collect::<Vec<f64>>();
    let mus = |p: &Point| p.multipliers.iter().flat_map(|m| [m.0, m.1]).collect::<Vec<f64>>();
    let checks: [(&str, bool); 9] = [
        ("p", b(stored.p) == b(again.p)),
        ("xs", eq(&flat(stored), &flat(again))),
        ("x1 … dxh", eq(&stored.x, &again.x)),
        ("mu_re, mu_im", eq(&mus(stored), &mus(again))),
        ("response", b(stored.response) == b(again.response)),
        (
            "switches, gap_min",
            stored.switches.map(|s| (s.count, b(s.nearest))) == again.switches.map(|s| (s.count, b(s.nearest))),
        ),
        ("wear_initial_max_um", stored.outcome.map(b) == again.outcome.map(b)),
        ("iterations, residual", stored.iterations == again.iterations && b(stored.residual) == b(again.residual)),
        (
            "tangent",
            match (&stored.tangent, &again.tangent) {
                (Some(a), Some(c)) => eq(a, c),
                (None, _) => true,
                (Some(_), None) => false,
            },
        ),
    ];
    match checks.iter().find(|c| !c.1) {
        None => Ok(()),
        Some((what, _)) => Err(format!("{what} differ")),
    }
}
