//! `curves.parquet` read back: each row through its declared schema into the
//! continuation's own types (a located point and the regular point its slice ended
//! next to), so that the directory check, `verify`'s re-derivation, `inspect` and `plot`
//! read one thing.

use super::branches::special;
use super::view::View;
use crate::integrate::continuation::{CurvePoint, Point, Special};
use crate::integrate::shooting::Switches;
use crate::model::{State, N_STATE};
use arrow_array::{Array, Float64Array, RecordBatch, UInt32Array};

/// One stored row of `curves.parquet`.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveRow {
    /// the job
    pub job_id: u64,
    /// the curve of the job
    pub curve: u32,
    /// the branch and point it starts from
    pub branch: u32,
    /// see `branch`
    pub point: u32,
    /// the kind it follows
    pub kind: Special,
    /// the second parameter
    pub parameter: String,
    /// the end of the range it runs towards
    pub towards: f64,
    /// the point's index along the curve (`None`: a failed curve's one row)
    pub k: Option<u32>,
    /// the point (`None` on a failed curve's row); its `before` holds only `p` and `xs`
    pub at: Option<CurvePoint>,
    /// why the curve ended (its last row)
    pub end: Option<String>,
}

/// Segment starts from a flat list of 18 entries each.
fn states(v: Vec<f64>, what: &str) -> Result<Vec<State>, String> {
    if v.is_empty() || v.len() % N_STATE != 0 {
        return Err(format!("{what} holds {} values, not a multiple of {N_STATE}", v.len()));
    }
    Ok(v.chunks(N_STATE).map(|c| std::array::from_fn(|k| c[k])).collect())
}

/// A point that holds only its parameter and segment starts (a slice's regular point).
pub fn bare(p: f64, xs: Vec<State>) -> Point {
    Point {
        p,
        x: xs[0],
        xs,
        multipliers: Vec::new(),
        response: f64::NAN,
        switches: None,
        outcome: None,
        special: None,
        p_err: None,
        iterations: 0,
        residual: f64::NAN,
        ds: 0.0,
        base: None,
        s: 0.0,
        tangent: None,
    }
}

/// The rows of a `curves` batch, in file order; `Err` names the first row that does not
/// hold what its status needs.
pub fn read(batch: &RecordBatch) -> Result<Vec<CurveRow>, String> {
    let v = View::new("curves", batch);
    let (job, curve, branch, point) = (v.u64("job_id")?, v.u32("curve")?, v.u32("branch")?, v.u32("point")?);
    let (kind, parameter, towards, k, p2) = (v.str("kind")?, v.str("parameter")?, v.f64("towards")?, v.u32("k")?, v.f64("p2")?);
    let (status, p, p_err, mu_re, mu_im) = (v.str("status")?, v.f64("p")?, v.f64("p_err")?, v.list("mu_re")?, v.list("mu_im")?);
    let (response, switches, gap, outcome) =
        (v.f64("response")?, v.u32("switches")?, v.f64("gap_min")?, v.f64("wear_initial_max_um")?);
    let (iterations, residual, s, xs) = (v.u32("iterations")?, v.f64("residual")?, v.f64("s")?, v.list("xs")?);
    let (before_p, before_xs, end) = (v.f64("before_p")?, v.list("before_xs")?, v.str("end")?);
    let opt_u32 = |a: &UInt32Array, i: usize| (!a.is_null(i)).then(|| a.value(i));
    let opt_f64 = |a: &Float64Array, i: usize| (!a.is_null(i)).then(|| a.value(i));
    let mut out = Vec::with_capacity(batch.num_rows());
    for i in 0..batch.num_rows() {
        let here = || format!("job {} curve {} row {i}", job.value(i), curve.value(i));
        let need = |x: Option<f64>, what: &str| x.ok_or_else(|| format!("{}: an ok point without {what}", here()));
        let kind_v = if kind.is_null(i) { "" } else { kind.value(i) };
        let kind_k = special(kind_v)
            .filter(|k| matches!(k, Special::Fold | Special::PeriodDoubling))
            .ok_or_else(|| format!("{}: kind = {kind_v:?}: must be fold or period_doubling", here()))?;
        let at = if status.is_null(i) || status.value(i) != "ok" {
            None
        } else {
            let list = |l, what: &str| View::list_values(l, i).ok_or_else(|| format!("{}: an ok point without {what}", here()));
            let xs_s = states(list(xs, "xs")?, "xs").map_err(|e| format!("{}: {e}", here()))?;
            let bxs = states(list(before_xs, "before_xs")?, "before_xs").map_err(|e| format!("{}: {e}", here()))?;
            let re = View::list_values(mu_re, i).unwrap_or_default();
            let im = View::list_values(mu_im, i).unwrap_or_default();
            if re.len() != im.len() {
                return Err(format!("{}: mu_re and mu_im differ in length", here()));
            }
            let point = Point {
                multipliers: re.into_iter().zip(im).collect(),
                response: need(opt_f64(response, i), "response")?,
                switches: opt_u32(switches, i)
                    .map(|c| Switches { count: u64::from(c), nearest: opt_f64(gap, i).unwrap_or(f64::NAN) }),
                outcome: opt_f64(outcome, i),
                special: Some(kind_k),
                p_err: opt_f64(p_err, i),
                iterations: opt_u32(iterations, i).ok_or_else(|| format!("{}: an ok point without iterations", here()))?,
                residual: need(opt_f64(residual, i), "residual")?,
                s: need(opt_f64(s, i), "s")?,
                ..bare(need(opt_f64(p, i), "p")?, xs_s)
            };
            let before = bare(need(opt_f64(before_p, i), "before_p")?, bxs);
            Some(CurvePoint { p2: need(opt_f64(p2, i), "p2")?, point, before })
        };
        out.push(CurveRow {
            job_id: job.value(i),
            curve: curve.value(i),
            branch: branch.value(i),
            point: point.value(i),
            kind: kind_k,
            parameter: if parameter.is_null(i) { String::new() } else { parameter.value(i).to_string() },
            towards: towards.value(i),
            k: opt_u32(k, i),
            at,
            end: (!end.is_null(i)).then(|| end.value(i).to_string()),
        });
    }
    Ok(out)
}
