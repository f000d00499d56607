//! `[system_i]` through the binary, read back from Parquet: System I from one
//! reference point for every job, so a sweep's System II is one system (issue 37,
//! point 4); the same in lanes and scalar, and verified.

use crate::common::{result_tables, run, tmp};
use arrow_array::{Array, Float64Array, RecordBatch, StringArray};
use std::path::Path;

fn runs(dir: &Path) -> RecordBatch {
    gearsweep::store::read_parquet(&dir.join("runs.parquet")).unwrap().0
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<u64> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap();
    a.values().iter().map(|x| x.to_bits()).collect()
}

fn strs(b: &RecordBatch, name: &str) -> Vec<Option<String>> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<StringArray>().unwrap().clone();
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i).to_string())).collect()
}

const BODY: &str = "system = \"II\"\n[params]\nD = 1.5\n[run]\nsample_period = 300\ntransient = 30\nrecord = 100\nsettle_extend = 3\n[grid]\nOmega = [1.0, 1.5, 1.6]\n[outputs]\npoincare = true\nlyapunov = true\n";

fn spec(d: &Path, name: &str, extra: &str) -> String {
    let p = d.join(format!("{name}.toml"));
    std::fs::write(&p, format!("name = \"{name}\"\n{BODY}{extra}")).unwrap();
    p.to_str().unwrap().to_string()
}

fn ok(args: &[&str]) {
    let (c, _, e) = run(args);
    assert_eq!(c, 0, "{args:?}: {e}");
}

#[test]
fn a_reference_system_i_gives_every_row_one_system_and_the_reference_row_is_todays() {
    let d = tmp("system-i");
    let own = spec(&d, "own", "");
    let fixed = spec(&d, "fixed", "[system_i]\nOmega = 1.5\n");
    let (a, b, c) = (d.join("a"), d.join("b"), d.join("c"));
    ok(&["run", &own, "--out", a.to_str().unwrap(), "--quiet"]);
    ok(&["run", &fixed, "--out", b.to_str().unwrap(), "--quiet", "--lanes", "1", "--threads", "1"]);
    ok(&["run", &fixed, "--out", c.to_str().unwrap(), "--quiet", "--lanes", "4", "--threads", "2"]);
    // scalar and lanes, one thread or two: the same tables, bit for bit (further
    // records, settle_extend, among them)
    assert_eq!(result_tables(&b), result_tables(&c));
    let extra =
        runs(&b).column_by_name("extra_records").unwrap().as_any().downcast_ref::<arrow_array::UInt32Array>().unwrap().clone();
    assert!(extra.values().iter().any(|&e| e > 0), "no row ran a further record: {extra:?}");
    let (ra, rb) = (runs(&a), runs(&b));
    // every row's System I is the one at Omega = 1.5, and says so
    for col in ["wear_initial_max_um", "mean_force_N", "flash_max_K"] {
        let (own, fixed) = (f64s(&ra, col), f64s(&rb, col));
        assert!(fixed.iter().all(|&x| x == own[1]), "{col}: {fixed:?} against {own:?}");
        assert!(own[0] != own[1] && own[2] != own[1], "{col}: System I does vary with Omega: {own:?}");
    }
    assert!(strs(&rb, "system_i_at").iter().all(|s| s.as_deref() == Some("Omega = 1.5")));
    assert!(strs(&ra, "system_i_at").iter().all(Option::is_none));
    // at the reference point the row is today's row, every column but the label
    for (name, col) in ra.schema().fields().iter().zip(ra.columns()) {
        if ["elapsed_s", "system_i_at"].contains(&name.name().as_str()) {
            continue;
        }
        let other = rb.column_by_name(name.name()).unwrap();
        assert!(col.slice(1, 1).to_data() == other.slice(1, 1).to_data(), "{}", name.name());
    }
    // elsewhere System II has another wear table, so another response
    assert_ne!(f64s(&ra, "rms_xh")[0], f64s(&rb, "rms_xh")[0]);
    // verify re-runs the rows through the same plan
    ok(&["verify", b.to_str().unwrap(), "--jobs", "3"]);
}

#[test]
fn a_bad_system_i_table_is_refused_with_what_is_allowed() {
    let d = tmp("system-i-bad");
    let cases = [
        ("[system_i]\nOmgea = 1.5\n", "unknown key [system_i] Omgea (did you mean Omega"),
        ("[system_i]\nb_c = 1e-5\n", "[system_i] b_c: not allowed"),
        ("[system_i]\nz_p = 30\n", "[system_i] z_p: not allowed"),
        ("[system_i]\nOmega = -1\n", "[system_i] Omega = -1: must be > 0"),
        ("[system_i]\nOmega = \"fast\"\n", "[system_i] Omega = \"fast\": must be a number"),
    ];
    for (i, (extra, want)) in cases.iter().enumerate() {
        let s = spec(&d, &format!("bad{i}"), extra);
        let (code, _, e) = run(&["run", &s, "--out", d.join(format!("out{i}")).to_str().unwrap(), "--quiet"]);
        assert_eq!(code, 2, "{extra}: {e}");
        assert!(e.contains(want), "{extra}: {e}");
        assert!(!d.join(format!("out{i}")).exists(), "{extra}: something was written");
    }
    for (text, want) in [
        ("system = \"I\"\n[system_i]\nOmega = 1.5\n", "with system = \"I\" System I is the system under study"),
        ("system = \"II\"\nsystem_i = 1.5\n", "system_i = 1.5: must be a table [system_i]"),
    ] {
        let p = d.join("top.toml");
        std::fs::write(&p, format!("name = \"top\"\n{text}")).unwrap();
        let (code, _, e) = run(&["run", p.to_str().unwrap(), "--out", d.join("o").to_str().unwrap(), "--quiet"]);
        assert_eq!(code, 2, "{e}");
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn run_settings_can_be_axes_and_a_row_holds_its_own() {
    let d = tmp("run-axes");
    let p = d.join("t.toml");
    let text = "name = \"t\"\nsystem = \"II\"\n[params]\nD = 1.45\n[run]\nsample_period = 300\nsettle_extend = 2\n[grid]\nOmega = [1.783]\ntransient = [40, 100]\nrecord = [100]\n[outputs]\npoincare = true\nlyapunov = true\n";
    std::fs::write(&p, text).unwrap();
    let out = d.join("o");
    ok(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let r = runs(&out);
    let col = |n: &str| r.column_by_name(n).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec();
    assert_eq!(col("transient"), [40.0, 100.0]);
    let done = r.column_by_name("periods_done").unwrap().as_any().downcast_ref::<arrow_array::UInt64Array>().unwrap();
    let extra = r.column_by_name("extra_records").unwrap().as_any().downcast_ref::<arrow_array::UInt32Array>().unwrap();
    for i in 0..2 {
        assert_eq!(done.value(i), 300 + [40, 100][i] + 100 * (1 + extra.value(i) as u64), "row {i}");
    }
    ok(&["verify", out.to_str().unwrap()]);
    // the rest stay in [run]
    for (grid, want) in [
        ("steps_per_period = [128, 256]", "steps_per_period: this run setting is checked together with other fields"),
        ("transient = [10, 20]\n[run]\ntransient = 5", "transient is both set in [run] and swept in [grid]"),
        ("transient = [10.5]", "[grid] transient = 10.5"),
    ] {
        std::fs::write(&p, format!("name = \"t\"\nsystem = \"II\"\n[grid]\n{grid}\n")).unwrap();
        let (code, _, e) = run(&["run", p.to_str().unwrap(), "--out", d.join("bad").to_str().unwrap(), "--quiet"]);
        assert_eq!(code, 2, "{grid}: {e}");
        assert!(e.contains(want), "{grid}: {e}");
    }
    std::fs::write(
        &p,
        "name = \"t\"\nsystem = \"II\"\n[grid]\ntransient = { from = 10, to = 20, step = 5 }\n[refine]\nlevels = 1\n",
    )
    .unwrap();
    let (code, _, e) = run(&["run", p.to_str().unwrap(), "--out", d.join("bad").to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{e}");
    assert!(e.contains("[refine]: transient is a run setting"), "{e}");
}
