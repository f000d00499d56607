//! Shared test helpers: the golden directory and tolerance checks.
#![allow(dead_code)]

pub mod oscillator;

use gearsweep::model::Params;
use serde_json::Value;
use std::path::PathBuf;

/// `../shared/golden` beside the repository. Missing is a failure, never a skip.
pub fn golden_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/golden");
    assert!(d.is_dir(), "golden directory {} is missing", d.display());
    d
}

pub fn load(name: &str) -> Value {
    let p = golden_dir().join(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("cannot read golden file {}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("golden file {} is not JSON: {e}", p.display()))
}

/// Tolerances of a golden file: |got − expected| ≤ abs + rel·|expected|.
#[derive(Clone, Copy, Debug)]
pub struct Tol {
    pub abs: f64,
    pub rel: f64,
}

impl Tol {
    pub fn of(v: &Value) -> Tol {
        Tol {
            abs: v.get("tolerance_abs").and_then(Value::as_f64).unwrap_or(0.0),
            rel: v["tolerance_rel"].as_f64().expect("golden file states tolerance_rel"),
        }
    }
    pub fn ok(&self, got: f64, want: f64) -> bool {
        (got - want).abs() <= self.abs + self.rel * want.abs()
    }
}

/// Collects mismatches so one run reports all of them.
#[derive(Default)]
pub struct Checker {
    pub failures: Vec<String>,
    pub checked: usize,
}

impl Checker {
    pub fn num(&mut self, tol: Tol, what: &str, got: f64, want: f64) {
        self.checked += 1;
        if !tol.ok(got, want) {
            self.failures.push(format!("{what}: got {got:e}, expected {want:e} (diff {:e})", (got - want).abs()));
        }
    }
    pub fn vec(&mut self, tol: Tol, what: &str, got: &[f64], want: &Value) {
        let want: Vec<f64> = want.as_array().expect("array").iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(got.len(), want.len(), "{what}: length");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            self.num(tol, &format!("{what}[{i}]"), *g, *w);
        }
    }
    pub fn finish(self, name: &str) {
        assert!(self.checked > 0, "{name}: nothing was checked");
        if !self.failures.is_empty() {
            panic!("{name}: {} of {} values off:\n{}", self.failures.len(), self.checked, self.failures.join("\n"));
        }
    }
}

/// Params from a golden case: defaults overridden by `physical` and `knobs` maps and
/// any extra top-level keys given.
pub fn params(physical: Option<&Value>, knobs: Option<&Value>, extra: &[(&str, &Value)]) -> Params {
    let mut map = serde_json::Map::new();
    for src in [physical, knobs].into_iter().flatten() {
        for (k, v) in src.as_object().expect("object") {
            map.insert(k.clone(), v.clone());
        }
    }
    for (k, v) in extra {
        map.insert(k.to_string(), (*v).clone());
    }
    serde_json::from_value(Value::Object(map)).expect("golden parameters deserialize into Params")
}

pub fn arr18(v: &Value) -> [f64; 18] {
    let a = v.as_array().expect("array");
    assert_eq!(a.len(), 18);
    let mut s = [0.0; 18];
    for i in 0..18 {
        s[i] = a[i].as_f64().unwrap();
    }
    s
}

pub fn vecf(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().unwrap()).collect()
}

/// Every table of a results directory without the timing column `elapsed_s`, for
/// comparing runs that must be identical.
pub fn result_tables(dir: &std::path::Path) -> Vec<(String, arrow_array::RecordBatch)> {
    let mut out = vec![];
    for t in ["runs", "poincare", "spectrum", "tables", "rounds", "trajectory", "bifurcations", "branches", "curves"] {
        let p = dir.join(format!("{t}.parquet"));
        if p.exists() {
            let (mut b, _) = gearsweep::store::read_parquet(&p).unwrap();
            if let Ok(i) = b.schema().index_of("elapsed_s") {
                b.remove_column(i);
            }
            out.push((t.to_string(), b));
        }
    }
    out
}

/// The gearsweep binary under test.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_gearsweep"))
}

/// Runs the binary: (exit code, stdout, stderr).
pub fn run(args: &[&str]) -> (i32, String, String) {
    let o = bin().args(args).output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

/// A fresh temporary directory for one test.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
