//! `gearsweep archive`: one `.tar.zst` file of a completed results directory — the
//! manifest, every table it records, the spec as `spec.toml`, the figures under
//! `plots/` and a generated `PROVENANCE.md` — streamed (one 1 MiB block in memory), with
//! every table checked against its recorded SHA-256 on the way in, written under a
//! temporary name and renamed when complete. Entries have fixed owners, modes and
//! times, so one directory always gives the same bytes.

use super::{completed_manifest, TempDir};
use crate::store::dir::ResultsDir;
use crate::store::manifest::{hex, shell_quote, FileSum, Manifest};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// What an archive holds.
#[derive(Debug, Clone)]
pub struct Archived {
    /// files written into it
    pub files: usize,
    /// their bytes before compression
    pub bytes: u64,
    /// the archive's size
    pub archive_bytes: u64,
}

/// Why an archive was not written.
#[derive(Debug)]
pub enum ArchiveError {
    /// the user's input (exit 2)
    Usage(String),
    /// a table differs from its recorded checksum, or the disk failed (exit 1)
    Failed(String),
    /// SIGINT or SIGTERM (exit 128 + signal)
    Interrupted(i32),
}

/// The zstd level: the tables are zstd-compressed Parquet already, so a fast level
/// loses almost nothing.
const LEVEL: i32 = 3;

/// Writes the archive of `dir` to `out` (which must not exist unless `force`).
pub fn write_archive(dir: &Path, out: &Path, force: bool, stop: &dyn Fn() -> Option<i32>) -> Result<Archived, ArchiveError> {
    let m = completed_manifest(dir).map_err(ArchiveError::Usage)?;
    let Some(files) = m.files.clone() else {
        return Err(ArchiveError::Usage(format!(
            "{}: manifest.json records no checksums (written by a gearsweep from before 2026-12-15); rerun the spec with this gearsweep, or merge the shards again, before archiving",
            dir.display()
        )));
    };
    if out.exists() && !force {
        return Err(ArchiveError::Usage(format!(
            "{}: exists; choose another --out or pass --force to replace it",
            out.display()
        )));
    }
    if out.is_dir() {
        return Err(ArchiveError::Usage(format!(
            "{}: is a directory; --out names the archive file, e.g. study.tar.zst",
            out.display()
        )));
    }
    let name = archive_root(dir, &m);
    let mut tmp_name = out.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = out.with_file_name(tmp_name);
    let r = write_to(&tmp, dir, &name, &m, &files, stop);
    match r {
        Ok(mut a) => {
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

fn header(size: u64, mode: u32, kind: tar::EntryType) -> tar::Header {
    let mut h = tar::Header::new_gnu();
    h.set_size(size);
    h.set_mode(mode);
    h.set_mtime(0);
    h.set_uid(0);
    h.set_gid(0);
    h.set_entry_type(kind);
    h
}

/// A reader that hashes what passes through and checks the stop flag every block.
struct Hashing<'a, R> {
    inner: R,
    hash: Sha256,
    stop: &'a dyn Fn() -> Option<i32>,
    stopped: Option<i32>,
}

impl<R: Read> Read for Hashing<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if let Some(s) = (self.stop)() {
            self.stopped = Some(s);
            return Err(std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted"));
        }
        let n = self.inner.read(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
}

fn write_to(
    tmp: &Path,
    dir: &Path,
    name: &str,
    m: &Manifest,
    files: &[FileSum],
    stop: &dyn Fn() -> Option<i32>,
) -> Result<Archived, ArchiveError> {
    let fail = |what: &Path, e: std::io::Error| ArchiveError::Failed(format!("{}: {e}", what.display()));
    let f = std::fs::File::create(tmp).map_err(|e| ArchiveError::Usage(format!("{}: cannot create: {e}", tmp.display())))?;
    let z = zstd::stream::write::Encoder::new(std::io::BufWriter::new(f), LEVEL).map_err(|e| fail(tmp, e))?;
    let mut tar = tar::Builder::new(z);
    let mut count = 0usize;
    let mut bytes = 0u64;
    let mut d = header(0, 0o755, tar::EntryType::Directory);
    tar.append_data(&mut d, format!("{name}/"), std::io::empty()).map_err(|e| fail(tmp, e))?;
    let manifest_text = std::fs::read(dir.join(Manifest::FILE)).map_err(|e| fail(&dir.join(Manifest::FILE), e))?;
    let prov = provenance(m, name);
    let texts: [(&str, &[u8]); 3] =
        [(Manifest::FILE, &manifest_text), ("spec.toml", m.spec_toml.as_bytes()), ("PROVENANCE.md", prov.as_bytes())];
    for (rel, data) in texts {
        let mut h = header(data.len() as u64, 0o644, tar::EntryType::Regular);
        tar.append_data(&mut h, format!("{name}/{rel}"), data).map_err(|e| fail(tmp, e))?;
        count += 1;
        bytes += data.len() as u64;
    }
    for f in files {
        let path = dir.join(&f.path);
        let file = std::fs::File::open(&path).map_err(|e| {
            ArchiveError::Failed(format!("{}: recorded in manifest.json but cannot be read: {e}", path.display()))
        })?;
        let len = file.metadata().map_err(|e| fail(&path, e))?.len();
        if len != f.bytes {
            return Err(ArchiveError::Failed(format!(
                "{}: {len} bytes, manifest.json records {}; run gearsweep verify {} to see what changed",
                path.display(),
                f.bytes,
                shell_quote(&dir.display().to_string())
            )));
        }
        let mut h = header(len, 0o644, tar::EntryType::Regular);
        let mut r = Hashing { inner: std::io::BufReader::with_capacity(1 << 20, file), hash: Sha256::new(), stop, stopped: None };
        let res = tar.append_data(&mut h, format!("{name}/{}", f.path), &mut r);
        if let Some(s) = r.stopped {
            return Err(ArchiveError::Interrupted(s));
        }
        res.map_err(|e| fail(&path, e))?;
        if hex(&r.hash.finalize()) != f.sha256 {
            return Err(ArchiveError::Failed(format!(
                "{}: differs from the SHA-256 in manifest.json; nothing was archived; run gearsweep verify {} to see what changed",
                path.display(),
                shell_quote(&dir.display().to_string())
            )));
        }
        count += 1;
        bytes += len;
    }
    // The figures, if any: every regular file under plots/, in name order.
    let plots = ResultsDir::new(dir).plots();
    if plots.is_dir() {
        let mut stack = vec![PathBuf::from("plots")];
        while let Some(rel) = stack.pop() {
            if let Some(s) = stop() {
                return Err(ArchiveError::Interrupted(s));
            }
            let mut h = header(0, 0o755, tar::EntryType::Directory);
            tar.append_data(&mut h, format!("{name}/{}/", rel.display()), std::io::empty()).map_err(|e| fail(tmp, e))?;
            let mut entries: Vec<_> =
                std::fs::read_dir(dir.join(&rel)).map_err(|e| fail(&dir.join(&rel), e))?.flatten().collect();
            entries.sort_by_key(|e| e.file_name());
            let mut subdirs = Vec::new();
            for e in entries {
                let ft = e.file_type().map_err(|x| fail(&e.path(), x))?;
                let r = rel.join(e.file_name());
                if ft.is_dir() {
                    subdirs.push(r);
                } else if ft.is_file() {
                    let file = std::fs::File::open(e.path()).map_err(|x| fail(&e.path(), x))?;
                    let len = file.metadata().map_err(|x| fail(&e.path(), x))?.len();
                    let mut h = header(len, 0o644, tar::EntryType::Regular);
                    tar.append_data(&mut h, format!("{name}/{}", r.display()), file).map_err(|x| fail(&e.path(), x))?;
                    count += 1;
                    bytes += len;
                }
            }
            stack.extend(subdirs.into_iter().rev());
        }
    }
    let z = tar.into_inner().map_err(|e| fail(tmp, e))?;
    let w = z.finish().map_err(|e| fail(tmp, e))?;
    let f = w.into_inner().map_err(|e| fail(tmp, e.into_error()))?;
    f.sync_all().map_err(|e| fail(tmp, e))?;
    Ok(Archived { files: count, bytes, archive_bytes: 0 })
}

/// `PROVENANCE.md`: who made the tables, from what, where, and how to check them.
pub fn provenance(m: &Manifest, name: &str) -> String {
    let mut s = String::new();
    let counts: Vec<String> = m.status_counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    s += &format!("# Provenance of `{name}`\n\n");
    if let Some(d) = &m.description {
        s += &format!("{d}\n\n");
    }
    s += "| | |\n|---|---|\n";
    s += &format!("| spec | `{}` (SHA-256 of plan order and text `{}`) |\n", m.spec_name, m.spec_hash);
    s += &format!("| system | {} |\n", m.system);
    s += &format!(
        "| jobs | {}{} |\n",
        m.jobs_here(),
        m.shard.as_deref().map(|k| format!(" (shard {k} of a plan of {})", m.jobs)).unwrap_or_default()
    );
    s += &format!("| status | {} |\n", counts.join(", "));
    s += &format!("| engine | gearsweep {} |\n", m.engine_version);
    s += &format!("| git commit | `{}` |\n", m.git_commit);
    s += &format!("| model | {} |\n", m.model_version);
    s += &format!("| command | `{}` |\n", m.command.as_deref().unwrap_or("(not recorded)"));
    s += &format!("| machine | {} ({} cores, {} {}) |\n", m.machine.hostname, m.machine.cpus, m.machine.os, m.machine.arch);
    s += &format!("| threads | {} |\n", m.threads);
    s += &format!("| wall time | {:.1} s |\n", m.wall_time_s);
    if let Some(from) = &m.merged_from {
        s += &format!("| merged from | {} |\n", from.join(", "));
    }
    s += "\n## Files\n\n| file | bytes | SHA-256 |\n|---|---:|---|\n";
    for f in m.files.iter().flatten() {
        s += &format!("| `{}` | {} | `{}` |\n", f.path, f.bytes, f.sha256);
    }
    s += "\n`manifest.json` is the record these come from; `spec.toml` is its spec text, byte for byte.\n";
    s += "\n## Check and reproduce\n\n```sh\n";
    s += &format!(
        "gearsweep verify {name}.tar.zst            # checksums, then a sample of jobs re-run and compared bit for bit\n"
    );
    s += &format!(
        "tar --zstd -xf {name}.tar.zst && gearsweep run {name}/spec.toml --out {name}-again   # the whole study again\n"
    );
    s += "```\n\n";
    s += &format!(
        "`verify --all` re-runs every job. Use the engine at git commit `{}` for bit-identical tables; another version may differ in round-off (`verify --tolerance REL` bounds it).\n\n## Spec\n\n```toml\n{}```\n",
        m.git_commit,
        if m.spec_toml.ends_with('\n') { m.spec_toml.clone() } else { format!("{}\n", m.spec_toml) }
    );
    s
}

/// Why an archive could not be unpacked.
#[derive(Debug)]
pub enum UnpackError {
    /// not an archive of a results directory (exit 2)
    Usage(String),
    /// SIGINT or SIGTERM
    Interrupted(i32),
}

/// An archive unpacked into a temporary directory, removed when dropped.
#[derive(Debug)]
pub struct Unpacked {
    _tmp: TempDir,
    root: PathBuf,
}

impl Unpacked {
    /// The results directory inside.
    pub fn root(&self) -> &Path {
        &self.root
    }
}

/// Unpacks a `.tar.zst` archive made by `gearsweep archive` into a temporary directory:
/// regular files and directories only, every path inside it (the tar crate refuses
/// `..` and absolute paths), one folder at the top holding a `manifest.json`.
pub fn unpack(file: &Path, stop: &dyn Fn() -> Option<i32>) -> Result<Unpacked, UnpackError> {
    let bad = |why: String| UnpackError::Usage(format!("{}: {why}", file.display()));
    let f = std::fs::File::open(file).map_err(|e| bad(format!("cannot read: {e}")))?;
    let tmp = TempDir::new("unpack").map_err(|e| bad(format!("cannot create a temporary directory: {e}")))?;
    let z =
        zstd::stream::read::Decoder::new(std::io::BufReader::new(f)).map_err(|e| bad(format!("not a .tar.zst archive: {e}")))?;
    let mut ar = tar::Archive::new(z);
    ar.set_preserve_permissions(false);
    ar.set_preserve_ownerships(false);
    let not_ours = |e: std::io::Error| bad(format!("not a .tar.zst archive of gearsweep results ({e})"));
    let mut tops = std::collections::BTreeSet::new();
    for entry in ar.entries().map_err(not_ours)? {
        if let Some(s) = stop() {
            return Err(UnpackError::Interrupted(s));
        }
        let mut entry = entry.map_err(not_ours)?;
        let kind = entry.header().entry_type();
        let path = entry.path().map_err(not_ours)?.into_owned();
        if !(kind.is_file() || kind.is_dir()) {
            return Err(bad(format!(
                "{}: an entry that is not a file or directory ({kind:?}); gearsweep archives hold none",
                path.display()
            )));
        }
        if let Some(top) = path.components().next() {
            tops.insert(top.as_os_str().to_os_string());
        }
        if !entry.unpack_in(tmp.path()).map_err(|e| bad(format!("{}: cannot unpack: {e}", path.display())))? {
            return Err(bad(format!("{}: a path outside the archive's folder", path.display())));
        }
    }
    let top = match tops.len() {
        1 => tmp.path().join(tops.into_iter().next().expect("one")),
        0 => return Err(bad("an empty archive".into())),
        n => return Err(bad(format!("{n} folders at the top; a gearsweep archive holds one"))),
    };
    if !top.join(Manifest::FILE).is_file() {
        return Err(bad("holds no manifest.json; not an archive of a gearsweep results directory".into()));
    }
    Ok(Unpacked { _tmp: tmp, root: top })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn archive_with(entries: &[(&str, tar::EntryType)]) -> PathBuf {
        let p = std::env::temp_dir().join(format!("gearsweep-archive-test-{}-{}.tar.zst", std::process::id(), entries.len()));
        let f = std::fs::File::create(&p).unwrap();
        let mut t = tar::Builder::new(zstd::stream::write::Encoder::new(f, 1).unwrap());
        for (path, kind) in entries {
            let mut h = header(0, 0o644, *kind);
            if kind.is_symlink() {
                t.append_link(&mut h, path, "/etc/passwd").unwrap();
            } else {
                t.append_data(&mut h, path, std::io::empty()).unwrap();
            }
        }
        t.into_inner().unwrap().finish().unwrap();
        p
    }

    fn refused(p: &Path) -> String {
        match unpack(p, &|| None) {
            Err(UnpackError::Usage(m)) => m,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn links_several_folders_and_no_manifest_are_refused() {
        let p = archive_with(&[("a/manifest.json", tar::EntryType::Regular), ("a/evil", tar::EntryType::Symlink)]);
        assert!(refused(&p).contains("a/evil: an entry that is not a file or directory"), "{}", refused(&p));
        let p = archive_with(&[
            ("a/manifest.json", tar::EntryType::Regular),
            ("b/x", tar::EntryType::Regular),
            ("c", tar::EntryType::Directory),
        ]);
        assert!(refused(&p).contains("3 folders at the top"), "{}", refused(&p));
        let p = archive_with(&[
            ("a/runs.parquet", tar::EntryType::Regular),
            ("a/x", tar::EntryType::Regular),
            ("a/y", tar::EntryType::Regular),
            ("a/z", tar::EntryType::Regular),
        ]);
        assert!(refused(&p).contains("holds no manifest.json"), "{}", refused(&p));
        let _ = std::fs::remove_file(p);
    }
}
