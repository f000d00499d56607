//! `verify` of a study: an archive made by `gearsweep archive DIR… --out
//! study.tar.zst`, or its unpacked folder. Its `study.json` against what the folder
//! holds (each directory's manifest by SHA-256, each included file by size and SHA-256,
//! nothing unrecorded), its `PROVENANCE.md` against the one the records give, and then
//! every results directory verified in full, each reported on its own.

use super::archive::study_provenance;
use super::format::Study;
use super::{verify_dir, Outcome, VerifyError, VerifyOptions};
use crate::signals::Signals;
use crate::store::dir::ResultsDir;
use crate::store::manifest::{short, Manifest};
use crate::sweep::check::{hash_file, CheckError};
use std::collections::BTreeSet;
use std::path::Path;

/// Every file under `dir`, as paths relative to `root` joined with '/', and anything
/// that is not a regular file or directory.
fn walk(root: &Path, dir: &Path, files: &mut BTreeSet<String>, odd: &mut Vec<String>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        let rel = p.strip_prefix(root).map(|r| r.to_string_lossy().into_owned()).unwrap_or_default();
        match e.file_type() {
            Ok(t) if t.is_dir() => walk(root, &p, files, odd),
            Ok(t) if t.is_file() => {
                files.insert(rel);
            }
            _ => odd.push(rel),
        }
    }
}

pub(super) fn verify_study(
    root: &Path,
    label: &str,
    opts: &VerifyOptions,
    signals: &Signals,
    say: &mut dyn FnMut(&str),
) -> Result<Outcome, VerifyError> {
    let bad = |w: String| VerifyError::Usage(format!("{label}: {w}"));
    let text = std::fs::read_to_string(root.join(Study::FILE)).map_err(|e| bad(format!("study.json: cannot read: {e}")))?;
    let st: Study = serde_json::from_str(&text).map_err(|e| bad(format!("study.json: not a gearsweep study index ({e})")))?;
    say(&format!(
        "study     {label}: {} results director{} and {} included file{}",
        st.directories.len(),
        if st.directories.len() == 1 { "y" } else { "ies" },
        st.files.len(),
        if st.files.len() == 1 { "" } else { "s" }
    ));
    let mut problems: Vec<String> = Vec::new();
    // what the study folder holds besides its records
    let names: Vec<String> = std::fs::read_dir(root)
        .map(|rd| rd.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    for n in &names {
        let known = n == Study::FILE
            || n == ResultsDir::PROVENANCE
            || (n == Study::FILES_DIR && !st.files.is_empty())
            || st.directories.iter().any(|d| &d.name == n);
        if !known {
            problems.push(format!("{n}: not recorded in study.json (an extra file or directory)"));
        }
    }
    // the included files
    let mut present = BTreeSet::new();
    let mut odd = Vec::new();
    walk(root, &root.join(Study::FILES_DIR), &mut present, &mut odd);
    for o in odd {
        problems.push(format!("{o}: not a regular file"));
    }
    let stop = || signals.raised();
    let mut ok_files = 0;
    for f in &st.files {
        let plain = f.path.starts_with("files/") && !f.path.split('/').any(|c| c.is_empty() || c == "." || c == "..");
        if !plain {
            problems.push(format!("study.json: the file {:?} is not a plain path under files/; it was not read", f.path));
            continue;
        }
        if !present.remove(&f.path) {
            problems.push(format!("{}: missing (study.json records {} bytes)", f.path, f.bytes));
            continue;
        }
        match hash_file(&root.join(&f.path), &stop) {
            Err(CheckError::Interrupted(s)) => return Err(VerifyError::Interrupted(s)),
            Err(CheckError::Usage(m)) => return Err(VerifyError::Usage(m)),
            Ok(Err(e)) => problems.push(format!("{}: cannot read: {e}", f.path)),
            Ok(Ok((n, _))) if n != f.bytes => {
                problems.push(format!("{}: changed ({n} bytes, study.json records {})", f.path, f.bytes))
            }
            Ok(Ok((_, sha))) if sha != f.sha256 => {
                problems.push(format!("{}: changed (SHA-256 {}…, study.json records {}…)", f.path, short(&sha), short(&f.sha256)))
            }
            Ok(Ok(_)) => ok_files += 1,
        }
    }
    for extra in present {
        problems.push(format!("{extra}: not recorded in study.json (an extra file)"));
    }
    let manifests = check_manifests(root, &st, &stop, &mut problems);
    say(&format!(
        "study     {ok_files} of {} included files match study.json; {} directory manifests checked",
        st.files.len(),
        manifests.len()
    ));
    // every directory, in full
    let mut out = Outcome { problems: problems.clone(), ..Outcome::default() };
    let mut failed = Vec::new();
    for d in &st.directories {
        let dir = root.join(&d.name);
        if !dir.join(Manifest::FILE).is_file() {
            failed.push(d.name.clone());
            continue;
        }
        let o = verify_dir(&dir, &format!("{label}: {}/", d.name), opts, signals, say)?;
        if !o.verified {
            failed.push(d.name.clone());
        }
        out.problems.extend(o.problems.into_iter().map(|p| format!("{}/{p}", d.name)));
        out.differences += o.differences;
        out.files_checked += o.files_checked;
        out.jobs = (out.jobs.0 + o.jobs.0, out.jobs.1 + o.jobs.1);
        out.columns += o.columns;
        out.values += o.values;
    }
    for p in &problems {
        say(&format!("DIFFERENT {p}"));
    }
    out.verified = problems.is_empty() && failed.is_empty();
    if out.verified {
        say(&format!("study     verified: all {} directories and {} included files", st.directories.len(), st.files.len()));
    } else {
        say(&format!(
            "study     NOT verified: {} problem{} in the study's records; directories not verified: {}",
            problems.len(),
            if problems.len() == 1 { "" } else { "s" },
            if failed.is_empty() { "none".to_string() } else { failed.join(", ") }
        ));
    }
    Ok(out)
}

/// Each directory's manifest against the SHA-256 study.json records, then the study's
/// PROVENANCE.md against the one they give: the manifests read.
fn check_manifests(root: &Path, st: &Study, stop: &dyn Fn() -> Option<i32>, problems: &mut Vec<String>) -> Vec<Manifest> {
    let mut manifests = Vec::new();
    for d in &st.directories {
        let dir = root.join(&d.name);
        match (Manifest::read(&dir), hash_file(&dir.join(Manifest::FILE), stop)) {
            (Ok(Some(m)), Ok(Ok((_, sha)))) => {
                if sha != d.manifest_sha256 {
                    problems.push(format!(
                        "{}/manifest.json: changed (SHA-256 {}…, study.json records {}…)",
                        d.name,
                        short(&sha),
                        short(&d.manifest_sha256)
                    ));
                }
                manifests.push(m);
            }
            (Err(e), _) => problems.push(format!("{}/: {e}", d.name)),
            _ => problems.push(format!("{}/: no manifest.json, but study.json lists the directory", d.name)),
        }
    }
    if manifests.len() == st.directories.len() {
        match std::fs::read_to_string(root.join(ResultsDir::PROVENANCE)) {
            Ok(t) if t == study_provenance(st, &manifests) => {}
            Ok(_) => problems.push("PROVENANCE.md: differs from the one study.json and the manifests give".into()),
            Err(e) => problems.push(format!("PROVENANCE.md: missing or unreadable ({e})")),
        }
    }
    manifests
}
