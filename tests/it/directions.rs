//! Issue 13, parts 4 and 5 through the binary, read back from Parquet: up- and
//! down-sweeps (`[run] direction = "both"`, descending axes, the `direction` column and
//! the overlay), and basin maps (`x0_*` axes, the `initial_state` and `attractor`
//! columns, `--color attractor`), deterministic across threads and shards.

use crate::common::{result_tables, run, tmp};
use arrow_array::{Array, Float64Array, ListArray, RecordBatch, StringArray, UInt32Array, UInt64Array};
use std::path::Path;

fn runs(dir: &Path) -> RecordBatch {
    gearsweep::store::read_parquet(&dir.join("runs.parquet")).unwrap().0
}

fn u64s(b: &RecordBatch, name: &str) -> Vec<u64> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().values().to_vec()
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    b.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
}

fn strs(b: &RecordBatch, name: &str) -> Vec<Option<String>> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<StringArray>().unwrap().clone();
    (0..a.len()).map(|i| a.is_valid(i).then(|| a.value(i).to_string())).collect()
}

fn lists(b: &RecordBatch, name: &str) -> Vec<Vec<f64>> {
    let a = b.column_by_name(name).unwrap().as_any().downcast_ref::<ListArray>().unwrap().clone();
    (0..a.len()).map(|i| a.value(i).as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()).collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

const SMALL: &str = "system = \"II\"\n[params]\nD = 1.5\n";
const SHORT: &str = "transient = 30\nrecord = 40\n";

fn write(d: &Path, name: &str, body: &str) -> String {
    let p = d.join(format!("{name}.toml"));
    std::fs::write(&p, format!("name = \"{name}\"\n{SMALL}{body}")).unwrap();
    p.to_str().unwrap().to_string()
}

fn ok(args: &[&str]) -> String {
    let (c, out, e) = run(args);
    assert_eq!(c, 0, "{args:?}: {e}");
    out + &e
}

#[test]
fn up_and_down_chains_run_each_way_from_the_initial_state() {
    let d = tmp("directions");
    let both = write(
        &d,
        "both",
        &format!(
            "[run]\n{SHORT}seed_from_previous = true\ndirection = \"both\"\n[grid]\nOmega = [1.0, 1.5, 2.0]\nzeta = [0.01, 0.02]\n[outputs]\npoincare = true\n"
        ),
    );
    let down = write(
        &d,
        "down",
        &format!("[run]\n{SHORT}seed_from_previous = true\n[grid]\nOmega = {{ from = 2.0, to = 1.0, step = -0.5 }}\nzeta = [0.01, 0.02]\n[outputs]\npoincare = true\n"),
    );
    let fresh =
        write(&d, "fresh", &format!("[run]\n{SHORT}[grid]\nOmega = [2.0]\nzeta = [0.01, 0.02]\n[outputs]\npoincare = true\n"));
    let o = |n: &str| d.join(n).to_str().unwrap().to_string();
    ok(&["run", &both, "--out", &o("both"), "--quiet"]);
    ok(&["run", &down, "--out", &o("down"), "--quiet"]);
    ok(&["run", &fresh, "--out", &o("fresh"), "--quiet"]);
    let r = runs(&d.join("both"));
    let (ids, omega, dir) = (u64s(&r, "job_id"), f64s(&r, "Omega"), strs(&r, "direction"));
    let (start, end) = (lists(&r, "initial_state"), lists(&r, "final_state"));
    assert_eq!(r.num_rows(), 12);
    // run order: the two up chains, then the two down chains, each walking Ω
    assert_eq!(ids, [0, 2, 4, 1, 3, 5, 10, 8, 6, 11, 9, 7]);
    assert_eq!(omega, [1.0, 1.5, 2.0, 1.0, 1.5, 2.0, 2.0, 1.5, 1.0, 2.0, 1.5, 1.0]);
    let want: Vec<Option<String>> = (0..12).map(|i| Some(if i < 6 { "up" } else { "down" }.to_string())).collect();
    assert_eq!(dir, want);
    let mut section6 = vec![0.0; 18];
    section6[8] = gearsweep::model::initial_state(&gearsweep::model::Params { D: 1.5, ..Default::default() })[8];
    for chain in 0..4 {
        let rows = chain * 3..chain * 3 + 3;
        assert_eq!(bits(&start[rows.start]), bits(&section6), "chain {chain} starts from section 6's state");
        for i in rows.start + 1..rows.end {
            assert_eq!(bits(&start[i]), bits(&end[i - 1]), "row {i} starts where row {} ended", i - 1);
        }
    }
    // the down half is the descending spec's run, and its first job a fresh job
    let rd = runs(&d.join("down"));
    assert_eq!(strs(&rd, "direction"), vec![Some("down".to_string()); 6]);
    assert_eq!(bits(&f64s(&rd, "rms_xh")), bits(&f64s(&r, "rms_xh")[6..]));
    let rf = runs(&d.join("fresh"));
    assert_eq!(strs(&rf, "direction"), vec![None, None]);
    let (fr, br) = (f64s(&rf, "rms_xh"), f64s(&r, "rms_xh"));
    assert_eq!(bits(&[fr[0], fr[1]]), bits(&[br[6], br[9]]));
    // threads and shards do not change a table
    ok(&["run", &both, "--out", &o("one"), "--threads", "1", "--quiet"]);
    for k in 0..3 {
        ok(&["run", &both, "--out", &o(&format!("s{k}")), "--shard", &format!("{k}/3"), "--quiet"]);
    }
    ok(&["merge", &o("s0"), &o("s1"), &o("s2"), "--out", &o("merged")]);
    let whole = result_tables(&d.join("both"));
    assert_eq!(whole, result_tables(&d.join("one")));
    assert_eq!(whole, result_tables(&d.join("merged")));
    let said = ok(&["verify", &o("both")]);
    assert!(said.contains("identical bit for bit"), "{said}");
    // the overlay: one series per direction
    let svg = d.join("bif.svg");
    ok(&["plot", &o("both"), "--kind", "bifurcation", "--select", "zeta=0.01", "--out", svg.to_str().unwrap()]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("up sweep") && text.contains("down sweep"), "the legend names both directions");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn basin_maps_number_the_attractors_of_equal_parameters() {
    let d = tmp("basins");
    // x0_xh repeats a value: those jobs are the same run and must share an attractor
    let spec = write(
        &d,
        "basin",
        &format!(
            "[run]\n{SHORT}[grid]\nOmega = [1.5, 2.5]\nx0_xh = [-1.0, 0.5, 0.5, 2.0]\nx0_dxh = [-1.0, 1.0]\n[outputs]\npoincare = true\n"
        ),
    );
    let o = |n: &str| d.join(n).to_str().unwrap().to_string();
    ok(&["run", &spec, "--out", &o("whole"), "--quiet"]);
    let r = runs(&d.join("whole"));
    let start = lists(&r, "initial_state");
    let (xh, dxh) = ([-1.0, 0.5, 0.5, 2.0], [-1.0, 1.0]);
    let a = r.column_by_name("attractor").unwrap().as_any().downcast_ref::<UInt32Array>().unwrap().clone();
    let status = strs(&r, "status");
    for id in 0..16usize {
        let (i, j) = ((id / 2) % 4, id % 2);
        let mut want = vec![0.0; 18];
        want[8] = xh[i];
        want[17] = dxh[j];
        assert_eq!(start[id], want, "job {id} starts from its x0 values");
        assert_eq!(a.is_valid(id), status[id].as_deref() == Some("ok"), "job {id}");
    }
    for omega in 0..2 {
        let base = omega * 8;
        // the first job of each Ω opens attractor 0; the repeated x0_xh = 0.5 share one
        assert_eq!(a.value(base), 0);
        for j in 0..2 {
            assert_eq!(a.value(base + 2 + j), a.value(base + 4 + j), "Ω #{omega}, x0_dxh #{j}");
        }
        let most = (base..base + 8).map(|i| a.value(i)).max().unwrap();
        let seen: std::collections::BTreeSet<u32> = (base..base + 8).map(|i| a.value(i)).collect();
        assert_eq!(seen.len() as u32, most + 1, "numbers are consecutive from 0");
    }
    // shards carry no number; the merge computes the same as the whole run
    for k in 0..3 {
        ok(&["run", &spec, "--out", &o(&format!("s{k}")), "--shard", &format!("{k}/3"), "--quiet"]);
        let s = runs(&d.join(format!("s{k}")));
        assert_eq!(s.column_by_name("attractor").unwrap().null_count(), s.num_rows());
    }
    ok(&["merge", &o("s0"), &o("s1"), &o("s2"), "--out", &o("merged")]);
    assert_eq!(result_tables(&d.join("whole")), result_tables(&d.join("merged")));
    let said = ok(&["verify", &o("whole"), "--all"]);
    assert!(said.contains("attractor numbers of all 16 jobs follow"), "{said}");
    let png = d.join("basin.png");
    let said = ok(&[
        "plot",
        &o("whole"),
        "--kind",
        "map",
        "--x",
        "x0_xh",
        "--y",
        "x0_dxh",
        "--select",
        "Omega=1.5",
        "--color",
        "attractor",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(said.contains("8 points"), "{said}");
    // what cannot be a basin map says why
    let plain = write(&d, "plain", &format!("[run]\n{SHORT}[grid]\nOmega = [1.5, 2.5]\nzeta = [0.01, 0.02]\n"));
    ok(&["run", &plain, "--out", &o("plain"), "--quiet"]);
    let (c, _, e) = run(&["plot", &o("plain"), "--kind", "map", "--color", "attractor", "--out", png.to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("no attractor numbers in runs: they are computed for grids over initial conditions"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn direction_and_initial_condition_mistakes_exit_2_with_the_reason() {
    let d = tmp("direction-errors");
    for (body, want) in [
        ("[run]\ndirection = \"both\"\n[grid]\nOmega = [1.0, 2.0]\n", "set [run] seed_from_previous = true"),
        ("[run]\nseed_from_previous = true\ndirection = \"sideways\"\n[grid]\nOmega = [1.0, 2.0]\n", "allowed: \"listed\""),
        ("[run]\nseed_from_previous = true\ndirection = \"both\"\n", "needs a [grid] axis"),
        (
            "[run]\nseed_from_previous = true\n[grid]\nx0_xh = [0.0, 1.0]\nOmega = [1.0, 2.0]\n[outputs]\npoincare = true\n",
            "an initial-condition axis cannot be the seed_from_previous chain's (first) axis",
        ),
        ("[grid]\nx0_xh = [0.0, 1.0]\n[outputs]\npoincare = false\n", "set [outputs] poincare = true"),
        ("[grid]\nx0_zz = [0.0, 1.0]\n", "unknown key [grid] x0_zz"),
    ] {
        let spec = write(&d, "bad", body);
        let (c, _, e) = run(&["plan", &spec]);
        assert_eq!(c, 2, "{body}: {e}");
        assert!(e.contains(want), "{body}: {e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
