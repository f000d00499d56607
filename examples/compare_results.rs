//! Compares the tables of two results directories column by column, bit for bit, all
//! columns but `elapsed_s`: the proof a behaviour-preserving refactor asks for.
//! `cargo run --release --example compare_results BEFORE AFTER` — with several
//! directories of spec results below BEFORE and AFTER (one per spec), every pair of
//! sub-directories of the same name is compared. Exit 0 when every column of BEFORE is
//! in AFTER with the same bits (columns only AFTER has are listed), else 1.
//! `--except COL,COL` leaves out columns whose meaning a change redefines on purpose
//! (issue 25: `motion_n`, null instead of 0 where there is no period, and `message`,
//! which now says why a row is unresolved); they are compared and counted, not failed.
use arrow_array::RecordBatch;
use gearsweep::store::compare::{first_difference, Cell};
use gearsweep::store::read_parquet;
use std::path::Path;

use gearsweep::store::rows::TABLES;

fn compare_dir(before: &Path, after: &Path, except: &[String]) -> Result<Vec<String>, String> {
    let mut notes = vec![];
    for t in TABLES {
        let (pb, pa) = (before.join(format!("{t}.parquet")), after.join(format!("{t}.parquet")));
        match (pb.exists(), pa.exists()) {
            (false, false) => continue,
            (true, false) | (false, true) => return Err(format!("{t}.parquet exists in only one of them")),
            _ => {}
        }
        let (b, _): (RecordBatch, _) = read_parquet(&pb).map_err(|e| e.to_string())?;
        let (a, _): (RecordBatch, _) = read_parquet(&pa).map_err(|e| e.to_string())?;
        if a.num_rows() != b.num_rows() {
            return Err(format!("{t}: {} rows before, {} after", b.num_rows(), a.num_rows()));
        }
        for f in b.schema().fields() {
            let name = f.name();
            if name == "elapsed_s" {
                continue;
            }
            let Some(ca) = a.column_by_name(name) else { return Err(format!("{t}.{name} is gone")) };
            if ca.data_type() != f.data_type() {
                return Err(format!("{t}.{name}: type {} before, {} after", f.data_type(), ca.data_type()));
            }
            let cb = b.column_by_name(name).expect("a column of its own schema");
            if except.iter().any(|e| e == name) {
                let differ = (0..cb.len()).filter(|&i| !Cell::at(cb.as_ref(), i).same_bits(&Cell::at(ca.as_ref(), i))).count();
                notes.push(format!("{t}.{name} left out: {differ} of {} rows differ", cb.len()));
                continue;
            }
            if let Some(i) = first_difference(cb.as_ref(), ca.as_ref()) {
                return Err(format!(
                    "{t}.{name} row {i}: {} before, {} after",
                    Cell::at(cb.as_ref(), i),
                    Cell::at(ca.as_ref(), i)
                ));
            }
        }
        for f in a.schema().fields() {
            if b.column_by_name(f.name()).is_none() {
                notes.push(format!("{t}.{} is new", f.name()));
            }
        }
        notes.push(format!("{t}: {} rows × {} columns identical", b.num_rows(), b.num_columns() - (t == "runs") as usize));
    }
    Ok(notes)
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut except = vec![];
    if let Some(i) = args.iter().position(|a| a == "--except") {
        if i + 1 < args.len() {
            except = args[i + 1].split(',').map(str::to_string).collect();
            args.drain(i..i + 2);
        }
    }
    let [before, after] = &args[..] else {
        eprintln!("usage: compare_results BEFORE AFTER [--except COL,COL]");
        std::process::exit(2);
    };
    let (before, after) = (Path::new(before), Path::new(after));
    let mut pairs = vec![];
    if before.join("runs.parquet").exists() {
        pairs.push((before.to_path_buf(), after.to_path_buf()));
    } else {
        let mut names: Vec<_> =
            std::fs::read_dir(before).unwrap().flatten().filter(|e| e.path().is_dir()).map(|e| e.file_name()).collect();
        names.sort();
        pairs.extend(names.into_iter().map(|n| (before.join(&n), after.join(&n))));
    }
    let mut failed = false;
    for (b, a) in pairs {
        match compare_dir(&b, &a, &except) {
            Ok(notes) => println!("{}: identical ({})", b.display(), notes.join("; ")),
            Err(e) => {
                failed = true;
                println!("{}: DIFFERENT: {e}", b.display());
            }
        }
    }
    std::process::exit(failed as i32);
}
