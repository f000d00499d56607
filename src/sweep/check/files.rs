//! The files: each recorded table against its size and SHA-256, and nothing else in
//! the directory but what may be there.

use super::found::{CheckError, Checked};
pub use crate::store::dir::is_figure;
use crate::store::dir::ResultsDir;
use crate::store::manifest::{hex, provenance, short, Manifest};
use crate::store::rows::FILES;
use std::collections::HashSet;
use std::path::Path;

/// The table file names a manifest may record.
pub(super) fn table_file(name: &str) -> bool {
    FILES.iter().any(|t| name == format!("{t}.parquet"))
}

/// Entries of a results directory that no checksum covers, each with what it may be.
const UNCOVERED_DIRS: [&str; 3] = [ResultsDir::PLOTS, ResultsDir::SLURM, ResultsDir::SHARDS];

/// The size and SHA-256 of a file, read in 1 MiB blocks with a stop check between them.
pub fn hash_file(path: &Path, stop: &dyn Fn() -> Option<i32>) -> Result<Result<(u64, String), std::io::Error>, CheckError> {
    use sha2::{Digest, Sha256};
    use std::io::Read;
    let mut f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) => return Ok(Err(e)),
    };
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        if let Some(s) = stop() {
            return Err(CheckError::Interrupted(s));
        }
        let k = match f.read(&mut buf) {
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Ok(Err(e)),
        };
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok(Ok((n, hex(&h.finalize()))))
}

/// A manifest without checksums: an engine before 1.0 wrote none, and without them no
/// table can be vouched for, so it is refused with the command that re-runs it.
fn no_checksums(m: &Manifest, dir: &Path) -> String {
    format!(
        "manifest.json: records no checksums (an older gearsweep, {} at commit {}, or an edit), so no table can be checked; re-run it with this gearsweep: gearsweep run SPEC --out {} --force",
        m.engine_version,
        short(&m.git_commit),
        crate::store::manifest::shell_quote(&dir.display().to_string())
    )
}

pub(super) fn check_files(dir: &Path, c: &mut Checked, stop: &dyn Fn() -> Option<i32>) -> Result<(), CheckError> {
    let m = &c.manifest;
    let mut problems = Vec::new();
    let Some(files) = &m.files else {
        c.problems.push(no_checksums(m, dir));
        return Ok(());
    };
    let (mut ok, mut bytes) = (0usize, 0u64);
    let mut listed: HashSet<&str> = HashSet::new();
    for f in files {
        if !table_file(&f.path) {
            problems.push(format!(
                "manifest.json: files entry {:?} is not a table file of a results directory (allowed: {}); it was not read",
                f.path,
                FILES.iter().map(|t| format!("{t}.parquet")).collect::<Vec<_>>().join(", ")
            ));
            continue;
        }
        if !listed.insert(f.path.as_str()) {
            problems.push(format!("manifest.json: files lists {} twice", f.path));
            continue;
        }
        c.files_checked += 1;
        let path = dir.join(&f.path);
        match std::fs::symlink_metadata(&path) {
            Err(_) => {
                problems.push(format!("{}: missing (manifest.json records {} bytes)", f.path, f.bytes));
                continue;
            }
            Ok(md) if !md.file_type().is_file() => {
                problems.push(format!(
                    "{}: not a regular file (a link or a directory); a results directory holds plain files",
                    f.path
                ));
                continue;
            }
            Ok(md) if md.len() != f.bytes => {
                problems.push(format!("{}: changed ({} bytes, manifest.json records {})", f.path, md.len(), f.bytes));
                continue;
            }
            Ok(_) => {}
        }
        match hash_file(&path, stop)? {
            Err(e) => problems.push(format!("{}: cannot read: {e}", f.path)),
            Ok((_, sha)) if sha != f.sha256 => problems.push(format!(
                "{}: changed (SHA-256 {}…, manifest.json records {}…)",
                f.path,
                short(&sha),
                short(&f.sha256)
            )),
            Ok(_) => {
                ok += 1;
                bytes += f.bytes;
            }
        }
    }
    // What else the directory holds.
    let mut names: Vec<(String, std::fs::FileType)> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten().filter_map(|e| Some((e.file_name().to_string_lossy().into_owned(), e.file_type().ok()?))).collect()
        })
        .unwrap_or_default();
    names.sort_by(|a, b| a.0.cmp(&b.0));
    for (n, ft) in &names {
        let n = n.as_str();
        if n == Manifest::FILE || listed.contains(n) {
            continue;
        }
        let ok_kind = match n {
            ".lock" => ft.is_file(),
            ResultsDir::PROVENANCE | ResultsDir::SPEC | ResultsDir::REPORT => ft.is_file(),
            _ if UNCOVERED_DIRS.contains(&n) => ft.is_dir(),
            _ => false,
        };
        if !ok_kind {
            problems.push(format!("{n}: not recorded in manifest.json (an extra file)"));
        }
    }
    let spec_toml = dir.join(ResultsDir::SPEC);
    if spec_toml.is_file() {
        match std::fs::read(&spec_toml) {
            Ok(b) if b == m.spec_toml.as_bytes() => {}
            Ok(_) => problems.push("spec.toml: differs from the spec manifest.json records (spec_toml)".into()),
            Err(e) => problems.push(format!("spec.toml: cannot read: {e}")),
        }
    }
    let prov = dir.join(ResultsDir::PROVENANCE);
    if prov.is_file() {
        match std::fs::read_to_string(&prov) {
            Ok(t) => {
                let name = t
                    .lines()
                    .next()
                    .and_then(|l| l.strip_prefix("# Provenance of `"))
                    .and_then(|l| l.strip_suffix('`'))
                    .unwrap_or("");
                if t != provenance(m, name) {
                    problems.push(
                        "PROVENANCE.md: differs from the one manifest.json gives (gearsweep archive writes it from the manifest)"
                            .into(),
                    );
                }
            }
            Err(e) => problems.push(format!("PROVENANCE.md: cannot read: {e}")),
        }
    }
    let plots = ResultsDir::new(dir).plots();
    if plots.is_dir() {
        check_plots(&plots, &mut problems);
    }
    c.lines.push(format!(
        "files     {ok} of {} table files match the size and SHA-256 in manifest.json ({:.1} MB)",
        files.len(),
        bytes as f64 / 1e6
    ));
    c.problems.extend(problems);
    Ok(())
}

/// `plots/` holds figures (and directories of them) only.
fn check_plots(plots: &Path, problems: &mut Vec<String>) {
    use crate::store::dir::{plots_entries, PlotsEntry};
    for e in plots_entries(plots) {
        match e {
            PlotsEntry::File(r) if is_figure(r.rsplit('/').next().unwrap_or("")) => {}
            PlotsEntry::Unreadable(r) => problems.push(format!("{r}: cannot be read")),
            PlotsEntry::File(r) | PlotsEntry::Other(r) => problems.push(format!(
                "{r}: not a figure (plots/ holds the .png, .svg, .csv and .md files gearsweep plot writes and .html pages; nothing else is covered by the manifest)"
            )),
        }
    }
}
