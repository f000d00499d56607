//! What a plot reads: a results directory's tables as numeric columns, the spec that made
//! them (from the Parquet metadata), and `--select` filters.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;

use crate::spec::Spec;
use crate::store::schema::fmt_value;

/// One table, its numeric columns as f64 (NaN where null) and its text columns.
#[derive(Debug, Default, Clone)]
pub struct Frame {
    pub rows: usize,
    pub num: BTreeMap<String, Vec<f64>>,
    pub text: BTreeMap<String, Vec<Option<String>>>,
}

impl Frame {
    pub fn from_batch(b: &RecordBatch) -> Frame {
        let mut f = Frame { rows: b.num_rows(), ..Frame::default() };
        for (field, col) in b.schema().fields().iter().zip(b.columns()) {
            let name = field.name().clone();
            let nulls = |i: usize| col.is_null(i);
            let v: Option<Vec<f64>> = match col.data_type() {
                DataType::Float64 => {
                    let a = col.as_primitive::<Float64Type>();
                    Some((0..a.len()).map(|i| if nulls(i) { f64::NAN } else { a.value(i) }).collect())
                }
                DataType::UInt64 => {
                    let a = col.as_primitive::<UInt64Type>();
                    Some((0..a.len()).map(|i| if nulls(i) { f64::NAN } else { a.value(i) as f64 }).collect())
                }
                DataType::UInt32 => {
                    let a = col.as_primitive::<UInt32Type>();
                    Some((0..a.len()).map(|i| if nulls(i) { f64::NAN } else { a.value(i) as f64 }).collect())
                }
                DataType::Boolean => {
                    let a = col.as_boolean();
                    Some((0..a.len()).map(|i| if nulls(i) { f64::NAN } else { a.value(i) as u8 as f64 }).collect())
                }
                DataType::Utf8 => {
                    let a = col.as_string::<i32>();
                    let t = (0..a.len()).map(|i| (!nulls(i)).then(|| a.value(i).to_string())).collect();
                    f.text.insert(name.clone(), t);
                    None
                }
                _ => None,
            };
            if let Some(v) = v {
                f.num.insert(name, v);
            }
        }
        f
    }

    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.num.get(name).map(|v| v.as_slice())
    }

    pub fn has(&self, name: &str) -> bool {
        self.num.contains_key(name) || self.text.contains_key(name)
    }
}

/// A results directory opened for plotting.
pub struct Results {
    pub dir: PathBuf,
    pub spec: Spec,
    pub runs: Frame,
    /// runs row of each job id
    pub row_of: HashMap<u64, usize>,
}

/// A failure the user can fix (bad directory, column, value): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

pub type PResult<T> = Result<T, PlotError>;

pub fn err<T>(m: impl Into<String>) -> PResult<T> {
    Err(PlotError(m.into()))
}

impl Results {
    pub fn open(dir: &Path) -> PResult<Results> {
        let rd = crate::store::dir::ResultsDir::new(dir);
        let runs_path = rd.runs();
        if !runs_path.is_file() {
            let hint = if rd.shards().is_dir() {
                " (a Slurm directory: plot it after the merge, or plot one DIR/shards/K)"
            } else if rd.parts().is_dir() {
                " (the run is not finished: finish it with `gearsweep run SPEC --resume`)"
            } else {
                ""
            };
            return err(format!("{}: not a results directory: no runs.parquet{hint}", dir.display()));
        }
        let (batch, meta) = crate::store::read_parquet(&runs_path).map_err(|e| PlotError(e.to_string()))?;
        let toml = meta.iter().find(|(k, _)| k == "spec_toml").map(|(_, v)| v.clone());
        let Some(toml) = toml else {
            return err(format!("{}: has no spec_toml metadata (not written by gearsweep)", runs_path.display()));
        };
        let name = meta.iter().find(|(k, _)| k == "spec_name").map(|(_, v)| v.as_str()).unwrap_or("spec");
        let spec = Spec::parse(Path::new(&format!("{name}.toml")), &toml)
            .map_err(|e| PlotError(format!("{}: its spec no longer parses: {e}", runs_path.display())))?;
        let mut runs = Frame::from_batch(&batch);
        add_initial_columns(&mut runs, &batch);
        let ids = runs.col("job_id").unwrap_or(&[]);
        let row_of = ids.iter().enumerate().map(|(i, id)| (*id as u64, i)).collect();
        Ok(Results { dir: dir.to_path_buf(), spec, runs, row_of })
    }

    /// Another table of the directory; an empty frame where the spec did not ask for it.
    pub fn table(&self, name: &str) -> PResult<Frame> {
        let p = crate::store::dir::ResultsDir::new(&self.dir).table(name);
        if !p.is_file() {
            return Ok(Frame::default());
        }
        let (b, _) = crate::store::read_parquet(&p).map_err(|e| PlotError(e.to_string()))?;
        Ok(Frame::from_batch(&b))
    }

    /// The column a user name stands for: a runs column, or a grid axis label (`zeta`,
    /// a zip group `D+mu_m`) standing for its first column.
    pub fn resolve(&self, name: &str) -> Option<String> {
        if self.runs.has(name) {
            return Some(name.to_string());
        }
        self.spec.axes.iter().find(|a| a.label == name).map(|a| a.columns[0].0.clone())
    }

    /// The first swept column (the default x of diagrams over the grid).
    pub fn first_axis(&self) -> Option<String> {
        self.spec.axes.first().map(|a| a.columns[0].0.clone())
    }

    /// Value of a runs column for a job (NaN if unknown).
    pub fn run_value(&self, job: u64, col: &str) -> f64 {
        match (self.row_of.get(&job), self.runs.col(col)) {
            (Some(&r), Some(c)) => c[r],
            _ => f64::NAN,
        }
    }

    /// Axes (first column of each) whose value differs between the given jobs, except
    /// `skip`: what tells one series from another.
    pub fn varying_axes(&self, jobs: &[u64], skip: &[&str]) -> Vec<String> {
        let mut out = Vec::new();
        for a in &self.spec.axes {
            let c = &a.columns[0].0;
            if a.columns.iter().any(|(n, _)| skip.contains(&n.as_str())) {
                continue;
            }
            let mut vals: Vec<f64> = jobs.iter().map(|j| self.run_value(*j, c)).collect();
            vals.sort_by(f64::total_cmp);
            vals.dedup();
            if vals.len() > 1 {
                out.push(c.clone());
            }
        }
        out
    }

    /// "D = 1.43, mu_m = 0.02" for a job over the given columns.
    pub fn label(&self, job: u64, cols: &[String]) -> String {
        cols.iter().map(|c| format!("{} = {}", symbol(c), fmt_value(self.run_value(job, c)))).collect::<Vec<_>>().join(", ")
    }
}

/// The entries of the `initial_state` list column as numeric columns `x0_xh`, … (the
/// names of the initial-condition axes), so that a basin map's axes read like any other.
fn add_initial_columns(f: &mut Frame, b: &RecordBatch) {
    use crate::model::STATE_NAMES;
    use crate::spec::INITIAL_PREFIX;
    let Some(list) = b.column_by_name("initial_state").and_then(|c| c.as_list_opt::<i32>()) else { return };
    for (k, name) in STATE_NAMES.iter().enumerate() {
        let v = (0..list.len())
            .map(|i| {
                if list.is_null(i) {
                    return f64::NAN;
                }
                let row = list.value(i);
                let row = row.as_primitive::<Float64Type>();
                if k < row.len() {
                    row.value(k)
                } else {
                    f64::NAN
                }
            })
            .collect();
        f.num.insert(format!("{INITIAL_PREFIX}{name}"), v);
    }
}

pub use crate::model::params::did_you_mean;

/// A `--select COLUMN=VALUE` or `COLUMN=LOW..HIGH` filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Select {
    pub column: String,
    pub cond: Cond,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Cond {
    /// numeric equality to within 1e-9 relative (grid values carry round-off)
    Eq(f64),
    /// low ≤ x < high
    Range(f64, f64),
    Text(String),
}

impl Cond {
    pub fn num(&self, x: f64) -> bool {
        match self {
            Cond::Eq(v) => (x - v).abs() <= 1e-9 * v.abs().max(1.0),
            Cond::Range(lo, hi) => x >= *lo && x < *hi,
            Cond::Text(_) => false,
        }
    }
}

pub fn parse_select(s: &str) -> PResult<Select> {
    let Some((col, val)) = s.split_once('=') else {
        return err(format!("--select {s}: expected COLUMN=VALUE or COLUMN=LOW..HIGH"));
    };
    let (col, val) = (col.trim().to_string(), val.trim());
    if col.is_empty() || val.is_empty() {
        return err(format!("--select {s}: expected COLUMN=VALUE or COLUMN=LOW..HIGH"));
    }
    let cond = if let Some((lo, hi)) = val.split_once("..") {
        match (lo.trim().parse::<f64>(), hi.trim().parse::<f64>()) {
            (Ok(a), Ok(b)) if a < b => Cond::Range(a, b),
            _ => return err(format!("--select {s}: a range is LOW..HIGH with numbers LOW < HIGH")),
        }
    } else if let Ok(v) = val.parse::<f64>() {
        Cond::Eq(v)
    } else {
        Cond::Text(val.to_string())
    };
    Ok(Select { column: col, cond })
}

impl Results {
    /// Applies the selections: those naming runs columns (or axis labels) choose jobs,
    /// those naming columns of `table` choose its rows. Returns the kept job ids (in id
    /// order) and the kept row indices of `table`.
    pub fn apply(&self, sel: &[Select], table: &Frame, table_name: &str) -> PResult<(Vec<u64>, Vec<usize>)> {
        let mut jobs: Vec<u64> = {
            let mut v: Vec<u64> = self.row_of.keys().copied().collect();
            v.sort_unstable();
            v
        };
        let mut row_sel = Vec::new();
        for s in sel {
            // On the runs table itself every selection chooses jobs; on another table a
            // column of that table chooses its rows.
            if table_name != "runs" && table.has(&s.column) && s.column != "job_id" {
                row_sel.push(s);
                continue;
            }
            let Some(col) = self.resolve(&s.column) else {
                let mut allowed: Vec<&str> = self.runs.num.keys().map(|s| s.as_str()).collect();
                allowed.extend(self.spec.axes.iter().map(|a| a.label.as_str()));
                allowed.extend(table.num.keys().map(|s| s.as_str()));
                let hint = did_you_mean(&s.column, allowed);
                return err(format!(
                    "--select {}: no column {} in runs or {table_name}{hint}; grid axes: {}",
                    s.column,
                    s.column,
                    self.spec.axes.iter().map(|a| a.label.as_str()).collect::<Vec<_>>().join(", ")
                ));
            };
            jobs.retain(|j| match (&s.cond, self.runs.text.get(&col)) {
                (Cond::Text(t), Some(c)) => c[self.row_of[j]].as_deref() == Some(t.as_str()),
                (Cond::Text(_), None) => false,
                (c, _) => c.num(self.run_value(*j, &col)),
            });
            if jobs.is_empty() {
                let mut vals: Vec<f64> = self.runs.col(&col).map(|c| c.to_vec()).unwrap_or_default();
                vals.sort_by(f64::total_cmp);
                vals.dedup();
                let shown: Vec<String> = vals.iter().take(12).map(|v| fmt_value(*v)).collect();
                let more = if vals.len() > 12 { format!(" … ({} values)", vals.len()) } else { String::new() };
                return err(format!(
                    "--select {}: no run matches; {col} takes the values {}{more}",
                    describe(s),
                    if shown.is_empty() { "(text)".to_string() } else { shown.join(", ") }
                ));
            }
        }
        let keep: std::collections::HashSet<u64> = jobs.iter().copied().collect();
        let ids = table.col("job_id");
        let rows: Vec<usize> = (0..table.rows)
            .filter(|&i| ids.is_none_or(|c| keep.contains(&(c[i] as u64))))
            .filter(|&i| {
                row_sel.iter().all(|s| match (&s.cond, table.text.get(&s.column)) {
                    (Cond::Text(t), Some(c)) => c[i].as_deref() == Some(t.as_str()),
                    (Cond::Text(_), None) => false,
                    (c, _) => c.num(table.num[&s.column][i]),
                })
            })
            .collect();
        Ok((jobs, rows))
    }
}

fn describe(s: &Select) -> String {
    match &s.cond {
        Cond::Eq(v) => format!("{}={v}", s.column),
        Cond::Range(a, b) => format!("{}={a}..{b}", s.column),
        Cond::Text(t) => format!("{}={t}", s.column),
    }
}

/// Short symbol of a column for legends and labels.
pub fn symbol(col: &str) -> String {
    match col {
        "Omega" => "Ω".into(),
        "mu_m" => "μm".into(),
        "mu" => "μ".into(),
        "zeta_h" => "ζ".into(),
        "kappa" => "κ".into(),
        "gamma" => "γ".into(),
        c => c.to_string(),
    }
}

/// Axis label with units (MODEL.md sections 1, 2, 11): the parameters' own and the plot's
/// derived quantities here, every table column's from the declared schema.
pub fn axis_label(col: &str) -> String {
    match col {
        "Omega" => "relative speed Ω = ω_h/ω_n".into(),
        "D" => "fractal dimension D".into(),
        "mu_m" => "tooth friction coefficient μm".into(),
        "zeta_h" => "damping ratio ζ".into(),
        "stiffness" => "mesh stiffness k̄ = k̄_h/(1 + k̄_h·c̄_Δ)".into(),
        "backlash" => "half backlash b̄0 + z̄(τ) (/ b_c)".into(),
        c if crate::spec::initial_index(c).is_some() => {
            let k = crate::spec::initial_index(c).expect("an initial-condition column");
            format!("initial {}", axis_label(crate::model::STATE_NAMES[k]))
        }
        c => match crate::store::schema::find_column(c) {
            Some(column) if !crate::model::Params::NAMES.contains(&c) && !crate::model::RunSettings::NAMES.contains(&c) => {
                column.axis_label()
            }
            _ => c.to_string(),
        },
    }
}
