//! `gearsweep archive`: one `.tar.zst` file of a completed results directory — the
//! manifest, every table it records, the spec as `spec.toml`, the figures under
//! `plots/` and a generated `PROVENANCE.md` — or of a whole study: several results
//! directories and the files a user names (scripts, notes), with one `study.json` index
//! and one `PROVENANCE.md`. Streamed (one 1 MiB block in memory); every
//! directory is checked for completeness and consistency ([`check_dir`]) before anything
//! is written, and every table against its recorded SHA-256 again on the way in; written
//! under a temporary name and renamed when complete. Entries have fixed owners, modes
//! and times, so the same inputs always give the same bytes.
//!
//! Reading an archive back is `super::unpack`; the format both share is `super::format`.

use super::format::{header, Study, StudyDir, MAX_FIGURE, MAX_FIGURES, MAX_FIGURE_FILES, MAX_RATIO, MIN_UNPACK};
use crate::store::dir::ResultsDir;
use crate::store::manifest::{hex, provenance, shell_quote, FileSum, Manifest};
use crate::sweep::check::{check_dir, is_figure, CheckError};
use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// What an archive holds.
#[derive(Debug, Clone)]
pub struct Archived {
    /// files written into it
    pub files: usize,
    /// their bytes before compression
    pub bytes: u64,
    /// the archive's size
    pub archive_bytes: u64,
    /// what an unpack counts against its bound: the files and their names
    pub unpacks_to: u64,
}

/// Why an archive was not written.
#[derive(Debug)]
pub enum ArchiveError {
    /// the user's input (exit 2)
    Usage(String),
    /// a directory differs from its manifest, or the disk failed (exit 1)
    Failed(String),
    /// SIGINT or SIGTERM (exit 128 + signal)
    Interrupted(i32),
}

/// The zstd level: the tables are zstd-compressed Parquet already, so a fast level
/// loses almost nothing.
const LEVEL: i32 = 3;

/// Whether `inner` lies inside (or is) `outer`, both made absolute through their nearest
/// existing ancestor (so a file that does not exist yet is placed correctly).
fn inside(inner: &Path, outer: &Path) -> bool {
    match (resolve(inner), std::fs::canonicalize(outer)) {
        (Some(i), Ok(o)) => i.starts_with(o),
        _ => false,
    }
}

/// `p` made absolute: its nearest existing ancestor canonicalised, the rest appended.
fn resolve(p: &Path) -> Option<PathBuf> {
    let abs = if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir().ok()?.join(p) };
    let mut rest = Vec::new();
    let mut cur = abs.as_path();
    loop {
        if let Ok(c) = std::fs::canonicalize(cur) {
            let mut out = c;
            for r in rest.iter().rev() {
                out.push(r);
            }
            return Some(out);
        }
        rest.push(cur.file_name()?.to_os_string());
        cur = cur.parent()?;
    }
}

/// Writes the archive of `dirs` (and, for a study, the files and directories `include`
/// names) to `out`, which must not exist unless `force` and must not lie inside any
/// input.
pub fn write_archive(
    dirs: &[PathBuf],
    include: &[PathBuf],
    out: &Path,
    force: bool,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<Archived, ArchiveError> {
    if dirs.is_empty() {
        return Err(ArchiveError::Usage("archive: name at least one results directory".into()));
    }
    for d in dirs.iter().chain(include) {
        if d.exists() && inside(out, d) {
            return Err(ArchiveError::Usage(format!(
                "--out {}: lies inside the input {}; the archive must be written outside what it archives (--force never replaces an input)",
                out.display(),
                d.display()
            )));
        }
    }
    if out.is_dir() {
        return Err(ArchiveError::Usage(format!(
            "{}: is a directory; --out names the archive file, e.g. study.tar.zst",
            out.display()
        )));
    }
    if out.exists() && !force {
        return Err(ArchiveError::Usage(format!(
            "{}: exists; choose another --out or pass --force to replace it",
            out.display()
        )));
    }
    // Every directory complete and consistent before a byte is written.
    let mut checked = Vec::new();
    for d in dirs {
        let c = check_dir(d, stop).map_err(|e| match e {
            CheckError::Usage(m) if !include.is_empty() && !d.join(Manifest::FILE).exists() => ArchiveError::Usage(format!(
                "{m} (each --include takes one path: to include several, repeat it, --include a --include b)"
            )),
            CheckError::Usage(m) => ArchiveError::Usage(m),
            CheckError::Interrupted(s) => ArchiveError::Interrupted(s),
        })?;
        if !c.problems.is_empty() {
            return Err(ArchiveError::Failed(c.refusal(d, "nothing was archived")));
        }
        let (pages, _) = super::pages_and_figures(d);
        match super::pages_not_written_here(d, &pages) {
            Ok(other) if other.is_empty() => {}
            Ok(other) => {
                return Err(ArchiveError::Failed(format!(
                    "{}: {} not the page gearsweep report writes from its tables (edited, or written by another gearsweep); write it again with gearsweep report {} --force, or remove it; nothing was archived",
                    d.display(),
                    other.join(", "),
                    shell_quote(&d.display().to_string())
                )))
            }
            Err(e) => return Err(ArchiveError::Failed(format!("{}: its page cannot be written again to compare: {e}", d.display()))),
        }
        checked.push(c.manifest);
    }
    let study = if dirs.len() == 1 && include.is_empty() { None } else { Some(plan_study(dirs, &checked, include, out)?) };
    let mut tmp_name = out.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = out.with_file_name(tmp_name);
    let r = match &study {
        None => write_to(&tmp, out, &|w| append_dir(w, &dirs[0], &archive_root(&dirs[0], &checked[0]), &checked[0], true, stop)),
        Some((st, incl)) => write_to(&tmp, out, &|w| append_study(w, st, dirs, &checked, incl, stop)),
    };
    match r {
        Ok(mut a) => {
            let packed = std::fs::metadata(&tmp).map(|m| m.len()).unwrap_or(0);
            if a.unpacks_to > packed.saturating_mul(MAX_RATIO).max(MIN_UNPACK) {
                let _ = std::fs::remove_file(&tmp);
                let largest = study.as_ref().and_then(|(_, incl)| incl.iter().max_by_key(|f| f.bytes));
                return Err(ArchiveError::Usage(format!(
                    "{}: would unpack to {} bytes, more than {MAX_RATIO} times its own {packed}, which verify refuses as a decompression bomb (gearsweep's tables hardly compress){}; nothing was archived",
                    out.display(),
                    a.unpacks_to,
                    match largest {
                        Some(f) => format!("; the largest included file is {} ({} bytes): compress it first (zstd {}) and include the .zst, or leave it out", f.from.display(), f.bytes, shell_quote(&f.from.display().to_string())),
                        None => String::new(),
                    }
                )));
            }
            std::fs::rename(&tmp, out).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                ArchiveError::Failed(format!("{}: {e}", out.display()))
            })?;
            a.archive_bytes = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
            Ok(a)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The folder name inside the archive: the directory's own name, else the spec's.
fn archive_root(dir: &Path, m: &Manifest) -> String {
    std::fs::canonicalize(dir)
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .filter(|n| !n.is_empty() && !n.starts_with('.'))
        .unwrap_or_else(|| m.spec_name.clone())
}

/// The name of a study: the archive's file name without `.tar.zst`.
fn study_name(out: &Path) -> String {
    let n = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = n.strip_suffix(".tar.zst").or_else(|| n.strip_suffix(".tzst")).unwrap_or(&n).to_string();
    if n.is_empty() || n.starts_with('.') {
        "study".into()
    } else {
        n
    }
}

/// An included file: where it is read from, and its path under `files/`.
struct Included {
    from: PathBuf,
    to: String,
    bytes: u64,
}

/// The index of a study and the files it includes (their checksums are taken while
/// they are packed).
fn plan_study(
    dirs: &[PathBuf],
    manifests: &[Manifest],
    include: &[PathBuf],
    out: &Path,
) -> Result<(Study, Vec<Included>), ArchiveError> {
    let usage = ArchiveError::Usage;
    let mut names = BTreeSet::new();
    let mut directories = Vec::new();
    for (d, m) in dirs.iter().zip(manifests) {
        let name = archive_root(d, m);
        if [Study::FILES_DIR, Study::FILE, ResultsDir::PROVENANCE].contains(&name.as_str()) {
            return Err(usage(format!(
                "{}: its folder in the study would be named {name:?}, a name the study's own index uses (study.json, PROVENANCE.md, files/); rename the directory, e.g. mv {} {}",
                d.display(),
                shell_quote(&d.display().to_string()),
                shell_quote(&format!("{}-results", d.display().to_string().trim_end_matches('/')))
            )));
        }
        if !names.insert(name.clone()) {
            return Err(usage(format!(
                "{}: a second directory named {name:?} in the study (folders are named after their directories; \"files\" holds the included files); rename one",
                d.display()
            )));
        }
        let sum = FileSum::of(d, Manifest::FILE).map_err(|e| ArchiveError::Failed(e.to_string()))?;
        directories.push(StudyDir { name, manifest_sha256: sum.sha256 });
    }
    let mut files: Vec<Included> = Vec::new();
    for p in include {
        let md = std::fs::symlink_metadata(p).map_err(|e| usage(format!("--include {}: cannot read: {e}", p.display())))?;
        let base = include_name(p)
            .ok_or_else(|| usage(format!("--include {}: names no file (give a file or a directory)", p.display())))?;
        if md.file_type().is_dir() {
            collect(p, &base, &mut files)?;
        } else if md.file_type().is_file() {
            files.push(Included { from: p.clone(), to: base, bytes: md.len() });
        } else {
            return Err(usage(format!(
                "--include {}: not a regular file or directory (a link, a socket or a FIFO); archives hold plain files",
                p.display()
            )));
        }
    }
    files.sort_by(|a, b| a.to.cmp(&b.to));
    for w in files.windows(2) {
        if w[0].to == w[1].to {
            return Err(usage(format!(
                "--include: {} and {} would both be files/{}; include each file once",
                w[0].from.display(),
                w[1].from.display(),
                w[0].to
            )));
        }
    }
    let study = Study {
        format: Study::FORMAT.into(),
        name: study_name(out),
        directories,
        files: files.iter().map(|f| FileSum { path: format!("files/{}", f.to), bytes: f.bytes, sha256: String::new() }).collect(),
    };
    Ok((study, files))
}

/// The path of an included file under `files/`: the path as given when it is relative
/// and stays below the working directory, else its last component.
fn include_name(p: &Path) -> Option<String> {
    let plain = !p.is_absolute() && p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    let parts: Vec<String> = if plain {
        p.components()
            .filter_map(|c| match c {
                Component::Normal(n) => Some(n.to_string_lossy().into_owned()),
                _ => None,
            })
            .collect()
    } else {
        vec![resolve(p)?.file_name()?.to_string_lossy().into_owned()]
    };
    (!parts.is_empty()).then(|| parts.join("/"))
}

fn collect(dir: &Path, rel: &str, out: &mut Vec<Included>) -> Result<(), ArchiveError> {
    let rd = std::fs::read_dir(dir).map_err(|e| ArchiveError::Usage(format!("--include {}: cannot read: {e}", dir.display())))?;
    for e in rd.flatten() {
        let p = e.path();
        let r = format!("{rel}/{}", e.file_name().to_string_lossy());
        let md = std::fs::symlink_metadata(&p).map_err(|x| ArchiveError::Usage(format!("--include {}: {x}", p.display())))?;
        if md.is_dir() {
            collect(&p, &r, out)?;
        } else if md.file_type().is_file() {
            out.push(Included { from: p, to: r, bytes: md.len() });
        } else {
            return Err(ArchiveError::Usage(format!(
                "--include {}: not a regular file or directory (a link, a socket or a FIFO); archives hold plain files",
                p.display()
            )));
        }
    }
    Ok(())
}

/// A reader that hashes what passes through, checks the stop flag every read, and
/// keeps its own read error (so a failure is blamed on the right file).
struct Hashing<'a, R> {
    inner: R,
    hash: Sha256,
    stop: &'a dyn Fn() -> Option<i32>,
    stopped: Option<i32>,
    read_error: Option<std::io::Error>,
}

impl<R: Read> Read for Hashing<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if let Some(s) = (self.stop)() {
            self.stopped = Some(s);
            // not ErrorKind::Interrupted, which io::copy retries
            return Err(std::io::Error::other("stopped by a signal"));
        }
        match self.inner.read(buf) {
            Ok(n) => {
                self.hash.update(&buf[..n]);
                Ok(n)
            }
            Err(e) => {
                let kind = e.kind();
                self.read_error = Some(e);
                Err(std::io::Error::new(kind, "read failed"))
            }
        }
    }
}

/// The tar stream being written, and what it has counted.
struct Writer {
    tar: tar::Builder<zstd::stream::write::Encoder<'static, std::io::BufWriter<std::fs::File>>>,
    out: PathBuf,
    count: usize,
    bytes: u64,
    /// bytes of the entries' names (a long name is an entry of its own)
    names: u64,
}

impl Writer {
    /// A write failure of the archive itself (ENOSPC, EIO): named after the archive.
    fn failed(&self, e: std::io::Error) -> ArchiveError {
        ArchiveError::Failed(format!("{}: cannot write the archive: {e}", self.out.display()))
    }
    fn dir(&mut self, path: &str) -> Result<(), ArchiveError> {
        self.names += path.len() as u64 + 2;
        let mut h = header(0, 0o755, tar::EntryType::Directory);
        self.tar.append_data(&mut h, format!("{path}/"), std::io::empty()).map_err(|e| self.failed(e))
    }
    fn text(&mut self, path: &str, data: &[u8]) -> Result<(), ArchiveError> {
        self.names += path.len() as u64 + 1;
        let mut h = header(data.len() as u64, 0o644, tar::EntryType::Regular);
        self.tar.append_data(&mut h, path, data).map_err(|e| self.failed(e))?;
        self.count += 1;
        self.bytes += data.len() as u64;
        Ok(())
    }
    /// Appends the file `from` as `path`, `len` bytes; returns its SHA-256.
    fn file(&mut self, path: &str, from: &Path, len: u64, stop: &dyn Fn() -> Option<i32>) -> Result<String, ArchiveError> {
        self.names += path.len() as u64 + 1;
        let file =
            std::fs::File::open(from).map_err(|e| ArchiveError::Failed(format!("{}: cannot be read: {e}", from.display())))?;
        let now = file.metadata().map_err(|e| ArchiveError::Failed(format!("{}: {e}", from.display())))?.len();
        if now != len {
            return Err(ArchiveError::Failed(format!(
                "{}: {now} bytes, {len} when it was checked a moment ago (is something writing it?); nothing was archived",
                from.display()
            )));
        }
        let mut h = header(len, 0o644, tar::EntryType::Regular);
        let mut r = Hashing {
            inner: std::io::BufReader::with_capacity(1 << 20, file),
            hash: Sha256::new(),
            stop,
            stopped: None,
            read_error: None,
        };
        let res = self.tar.append_data(&mut h, path, &mut r);
        if let Some(s) = r.stopped {
            return Err(ArchiveError::Interrupted(s));
        }
        if let Some(e) = r.read_error {
            return Err(ArchiveError::Failed(format!("{}: cannot be read: {e}", from.display())));
        }
        res.map_err(|e| self.failed(e))?;
        self.count += 1;
        self.bytes += len;
        Ok(hex(&r.hash.finalize()))
    }
}

fn write_to(tmp: &Path, out: &Path, body: &dyn Fn(&mut Writer) -> Result<(), ArchiveError>) -> Result<Archived, ArchiveError> {
    let f = std::fs::File::create(tmp).map_err(|e| ArchiveError::Usage(format!("{}: cannot create: {e}", tmp.display())))?;
    let fail = |e: std::io::Error| ArchiveError::Failed(format!("{}: cannot write the archive: {e}", out.display()));
    let z = zstd::stream::write::Encoder::new(std::io::BufWriter::new(f), LEVEL).map_err(fail)?;
    let mut w = Writer { tar: tar::Builder::new(z), out: out.to_path_buf(), count: 0, bytes: 0, names: 0 };
    body(&mut w)?;
    let (count, bytes, names) = (w.count, w.bytes, w.names);
    let z = w.tar.into_inner().map_err(fail)?;
    let b = z.finish().map_err(fail)?;
    let f = b.into_inner().map_err(|e| fail(e.into_error()))?;
    f.sync_all().map_err(fail)?;
    Ok(Archived { files: count, bytes, archive_bytes: 0, unpacks_to: bytes + names })
}

/// Appends one results directory as the folder `name`: manifest.json first, then (with
/// `own_provenance`) spec.toml and PROVENANCE.md, the tables, and the figures.
fn append_dir(
    w: &mut Writer,
    dir: &Path,
    name: &str,
    m: &Manifest,
    own_provenance: bool,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), ArchiveError> {
    w.dir(name)?;
    let mpath = dir.join(Manifest::FILE);
    let manifest_text = std::fs::read(&mpath).map_err(|e| ArchiveError::Failed(format!("{}: {e}", mpath.display())))?;
    w.text(&format!("{name}/{}", Manifest::FILE), &manifest_text)?;
    w.text(&format!("{name}/spec.toml"), m.spec_toml.as_bytes())?;
    if own_provenance {
        w.text(&format!("{name}/PROVENANCE.md"), provenance(m, name).as_bytes())?;
    }
    for f in m.files.iter().flatten() {
        let path = dir.join(&f.path);
        let sha = w.file(&format!("{name}/{}", f.path), &path, f.bytes, stop)?;
        if sha != f.sha256 {
            return Err(ArchiveError::Failed(format!(
                "{}: differs from the SHA-256 in manifest.json (it changed while being archived?); nothing was archived; run gearsweep verify {} to see what changed",
                path.display(),
                shell_quote(&dir.display().to_string())
            )));
        }
    }
    // The figures, if any: every figure under plots/, in name order, each folder just
    // before its first figure (an empty folder is not written: nothing records it).
    let plots = ResultsDir::new(dir).plots();
    if plots.is_dir() {
        let (mut figures, mut count) = (0u64, 0usize);
        let mut written: BTreeSet<PathBuf> = BTreeSet::new();
        let mut stack = vec![PathBuf::from(ResultsDir::PLOTS)];
        while let Some(rel) = stack.pop() {
            if let Some(s) = stop() {
                return Err(ArchiveError::Interrupted(s));
            }
            let here = dir.join(&rel);
            let mut entries: Vec<_> = std::fs::read_dir(&here)
                .map_err(|e| ArchiveError::Failed(format!("{}: {e}", here.display())))?
                .flatten()
                .collect();
            entries.sort_by_key(|e| e.file_name());
            let mut subdirs = Vec::new();
            for e in entries {
                let ft = e.file_type().map_err(|x| ArchiveError::Failed(format!("{}: {x}", e.path().display())))?;
                let r = rel.join(e.file_name());
                if ft.is_dir() {
                    subdirs.push(r);
                } else if ft.is_file() && is_figure(&e.file_name().to_string_lossy()) {
                    let len = e.metadata().map_err(|x| ArchiveError::Failed(format!("{}: {x}", e.path().display())))?.len();
                    figures += len;
                    count += 1;
                    if len > MAX_FIGURE || figures > MAX_FIGURES || count > MAX_FIGURE_FILES {
                        return Err(ArchiveError::Usage(format!(
                            "{}: {len} bytes; an archive holds figures of at most {} MiB, {} GiB and {MAX_FIGURE_FILES} files in one directory (what verify unpacks); move it out of plots/ or --include it",
                            e.path().display(),
                            MAX_FIGURE >> 20,
                            MAX_FIGURES >> 30
                        )));
                    }
                    for folder in rel.ancestors().collect::<Vec<_>>().into_iter().rev().filter(|f| !f.as_os_str().is_empty()) {
                        if written.insert(folder.to_path_buf()) {
                            w.dir(&format!("{name}/{}", folder.display()))?;
                        }
                    }
                    w.file(&format!("{name}/{}", r.display()), &e.path(), len, stop)?;
                }
            }
            stack.extend(subdirs.into_iter().rev());
        }
    }
    // The report page, if `gearsweep report` wrote one.
    let page = dir.join(ResultsDir::REPORT);
    if page.is_file() {
        let len = page.metadata().map_err(|x| ArchiveError::Failed(format!("{}: {x}", page.display())))?.len();
        if len > MAX_FIGURE {
            return Err(ArchiveError::Usage(format!(
                "{}: {len} bytes; an archive holds figures and reports of at most {} MiB",
                page.display(),
                MAX_FIGURE >> 20
            )));
        }
        w.file(&format!("{name}/{}", ResultsDir::REPORT), &page, len, stop)?;
    }
    Ok(())
}

fn append_study(
    w: &mut Writer,
    study: &Study,
    dirs: &[PathBuf],
    manifests: &[Manifest],
    include: &[Included],
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), ArchiveError> {
    // The included files are hashed first (into a sink), so study.json, written first,
    // can record their checksums; they are hashed again on the way in.
    let mut st = study.clone();
    for (f, rec) in include.iter().zip(st.files.iter_mut()) {
        let sum = crate::sweep::check::hash_file(&f.from, stop)
            .map_err(|e| match e {
                CheckError::Interrupted(s) => ArchiveError::Interrupted(s),
                CheckError::Usage(m) => ArchiveError::Usage(m),
            })?
            .map_err(|e| ArchiveError::Failed(format!("{}: cannot be read: {e}", f.from.display())))?;
        if sum.0 != f.bytes {
            return Err(ArchiveError::Usage(format!(
                "--include {}: the file system gives its size as {} bytes, but {} were read (a pseudo-file such as those under /proc, or a file being written); include a copy of it instead, e.g. cp {} copy.txt",
                f.from.display(),
                f.bytes,
                sum.0,
                shell_quote(&f.from.display().to_string())
            )));
        }
        rec.bytes = sum.0;
        rec.sha256 = sum.1;
    }
    let top = st.name.clone();
    w.dir(&top)?;
    w.text(&format!("{top}/{}", Study::FILE), st.to_json().as_bytes())?;
    w.text(&format!("{top}/PROVENANCE.md"), study_provenance(&st, manifests).as_bytes())?;
    for ((d, m), sd) in dirs.iter().zip(manifests).zip(&st.directories) {
        append_dir(w, d, &format!("{top}/{}", sd.name), m, false, stop)?;
    }
    if !include.is_empty() {
        w.dir(&format!("{top}/files"))?;
        let mut made = BTreeSet::new();
        for (f, rec) in include.iter().zip(&st.files) {
            // the folders of the file, once each
            let mut acc = String::from(Study::FILES_DIR);
            let parts: Vec<&str> = f.to.split('/').collect();
            for p in &parts[..parts.len() - 1] {
                acc = format!("{acc}/{p}");
                if made.insert(acc.clone()) {
                    w.dir(&format!("{top}/{acc}"))?;
                }
            }
            let sha = w.file(&format!("{top}/{}", rec.path), &f.from, rec.bytes, stop)?;
            if sha != rec.sha256 {
                return Err(ArchiveError::Failed(format!(
                    "{}: changed while being archived; nothing was archived",
                    f.from.display()
                )));
            }
        }
    }
    Ok(())
}

/// The one `PROVENANCE.md` of a study: its directories and files, and each directory's
/// own provenance below.
pub fn study_provenance(st: &Study, manifests: &[Manifest]) -> String {
    let mut s = format!("# Provenance of the study `{}`\n\n", st.name);
    s += "| directory | spec | system | jobs | status | engine | git commit |\n|---|---|---|---:|---|---|---|\n";
    for (d, m) in st.directories.iter().zip(manifests) {
        let counts: Vec<String> = m.status_counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
        s += &format!(
            "| `{}/` | `{}` | {} | {}{} | {} | {} | `{}` |\n",
            d.name,
            m.spec_name,
            m.system,
            m.jobs_here(),
            m.shard.as_deref().map(|k| format!(" (shard {k})")).unwrap_or_default(),
            counts.join(", "),
            m.engine_version,
            crate::store::manifest::short(&m.git_commit)
        );
    }
    if !st.files.is_empty() {
        s += "\n## Included files\n\n| file | bytes | SHA-256 |\n|---|---:|---|\n";
        for f in &st.files {
            s += &format!("| `{}` | {} | `{}` |\n", f.path, f.bytes, f.sha256);
        }
    }
    s += &format!(
        "\n## Check\n\n```sh\ngearsweep verify {}    # every directory: checksums, completeness, then a sample of jobs re-run\n```\n\n`study.json` indexes the directories (with the SHA-256 of each manifest.json) and the included files.\n",
        shell_quote(&format!("{}.tar.zst", st.name))
    );
    for (d, m) in st.directories.iter().zip(manifests) {
        // each directory's own provenance, but for its single-archive commands
        let own = provenance(m, &d.name);
        let (before, after) = own.split_once("\n## Check and reproduce").unwrap_or((&own, ""));
        let spec = after.split_once("\n## Spec").map(|(_, x)| x).unwrap_or("");
        s += "\n---\n\n";
        for line in before.lines() {
            if line.starts_with('#') {
                s += "#";
            }
            s += line;
            s += "\n";
        }
        s += &format!(
            "\nAgain: `tar --zstd -xf {} && gearsweep run {} --out {}`\n\n### Spec{spec}",
            shell_quote(&format!("{}.tar.zst", st.name)),
            shell_quote(&format!("{}/{}/spec.toml", st.name, d.name)),
            shell_quote(&format!("{}-again", d.name))
        );
    }
    s
}
