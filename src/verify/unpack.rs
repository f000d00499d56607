//! Unpacking an archive (for `verify`, `inspect`, `plot`) into a temporary directory,
//! bounded by what the archive's own records allow: its first file is `manifest.json`
//! (one results directory) or `study.json` (a study), and after it only the entries
//! those record (plus `spec.toml`, `PROVENANCE.md` and figures under `plots/`), each at
//! most its recorded size, copied in 1 MiB blocks with a stop check between them, the
//! total at most [`MAX_RATIO`] times the archive.

use super::format::{Study, MAX_ENTRIES, MAX_FIGURE, MAX_FIGURES, MAX_FIGURE_FILES, MAX_INDEX, MAX_RATIO, MIN_UNPACK};
use super::TempDir;
use crate::store::dir::ResultsDir;
use crate::store::manifest::{hex, Manifest};
use crate::sweep::check::is_figure;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};

/// Why an archive could not be unpacked.
#[derive(Debug)]
pub enum UnpackError {
    /// not an archive of gearsweep results, or one whose entries its records do not
    /// allow (exit 2)
    Usage(String),
    /// the temporary directory could not be written (exit 1)
    Storage(String),
    /// SIGINT or SIGTERM
    Interrupted(i32),
}

/// An archive unpacked into a temporary directory, removed when dropped.
#[derive(Debug)]
pub struct Unpacked {
    _tmp: TempDir,
    root: PathBuf,
    study: Option<Study>,
}

impl Unpacked {
    /// The results directory inside (of a study: the study's folder).
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// The study's index, for a study archive.
    pub fn study(&self) -> Option<&Study> {
        self.study.as_ref()
    }
}

/// What one folder of the archive may still hold: the entries its manifest records.
#[derive(Default)]
struct Allowed {
    /// relative path → the exact size recorded
    exact: BTreeMap<String, u64>,
    /// PROVENANCE.md: at most this many bytes
    provenance: Option<u64>,
    /// bytes of figures so far
    figures: u64,
    /// figure files so far
    figure_files: usize,
}

impl Allowed {
    fn of(m: &Manifest, own_provenance: bool) -> Allowed {
        let mut exact: BTreeMap<String, u64> = m.files.iter().flatten().map(|f| (f.path.clone(), f.bytes)).collect();
        exact.insert(ResultsDir::SPEC.into(), m.spec_toml.len() as u64);
        Allowed {
            exact,
            provenance: own_provenance.then(|| (1 << 20) + 4 * m.spec_toml.len() as u64),
            figures: 0,
            figure_files: 0,
        }
    }
}

/// The folders of the archive seen so far: `None` before the index (manifest.json or
/// study.json), then what each results folder may hold.
struct Layout {
    top: Option<String>,
    study: Option<Study>,
    /// results folder (relative to the top; "" for a single archive) → its rules, once
    /// its manifest.json has been read
    dirs: BTreeMap<String, Allowed>,
    /// files/… of a study, with their recorded sizes
    files: BTreeMap<String, u64>,
    single: bool,
}

/// The components of an entry path, or why it is refused.
fn entry_parts(path: &Path) -> Result<Vec<String>, String> {
    let mut v = Vec::new();
    for c in path.components() {
        match c {
            Component::Normal(n) => match n.to_str() {
                Some(s) if !s.is_empty() => v.push(s.to_string()),
                _ => return Err("a path that is not UTF-8".into()),
            },
            Component::CurDir => {}
            _ => return Err("a path outside the archive's folder".into()),
        }
    }
    if v.is_empty() {
        return Err("an empty path".into());
    }
    if v.len() > 16 {
        return Err("a path more than 16 folders deep".into());
    }
    Ok(v)
}

/// The longest name a long-name header may give (PATH_MAX).
const MAX_NAME: u64 = 4096;
/// Folders that hold no file yet, at most: a folder comes just before its files.
const MAX_EMPTY: usize = 64;

/// An entry's path for a message, cut to 200 characters.
fn clip_path(p: &Path) -> String {
    let s = p.display().to_string();
    if s.chars().count() > 200 {
        format!("{}…", s.chars().take(200).collect::<String>())
    } else {
        s
    }
}

/// The folder entries that no file has been found in yet: a folder is allowed only as
/// the parent of a file, and gearsweep archive writes each just before its files.
#[derive(Default)]
struct EmptyFolders {
    pending: std::collections::BTreeSet<String>,
}

impl EmptyFolders {
    fn folder(&mut self, parts: &[String]) -> Result<(), String> {
        self.pending.insert(parts.join("/"));
        if self.pending.len() > MAX_EMPTY {
            return Err(format!(
                "more than {MAX_EMPTY} folders with no file in them yet (the first: {}/); gearsweep archive writes a folder only just before its files",
                self.pending.iter().next().map(String::as_str).unwrap_or("")
            ));
        }
        Ok(())
    }
    fn file(&mut self, parts: &[String]) {
        for k in 1..parts.len() {
            self.pending.remove(&parts[..k].join("/"));
        }
    }
}

/// Why an entry's data was not copied.
enum Copy {
    Short(u64),
    Read(std::io::Error),
    Write(std::io::Error),
    Stopped(i32),
}

/// Copies `size` bytes of `entry` to `dest` in blocks of `buf`, polling `stop` between
/// them; returns the data too when `keep` (an index, read as it is unpacked).
fn copy_entry<R: Read>(
    entry: &mut tar::Entry<'_, R>,
    dest: &Path,
    size: u64,
    keep: bool,
    buf: &mut [u8],
    stop: &dyn Fn() -> Option<i32>,
) -> Result<Vec<u8>, Copy> {
    let mut out = std::fs::File::create(dest).map_err(Copy::Write)?;
    let (mut left, mut data) = (size, Vec::new());
    while left > 0 {
        if let Some(s) = stop() {
            return Err(Copy::Stopped(s));
        }
        let want = buf.len().min(left as usize);
        let n = match entry.read(&mut buf[..want]) {
            Ok(0) => return Err(Copy::Short(size - left)),
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Copy::Read(e)),
        };
        out.write_all(&buf[..n]).map_err(Copy::Write)?;
        if keep {
            data.extend_from_slice(&buf[..n]);
        }
        left -= n as u64;
    }
    Ok(data)
}

/// An extension header, handled before anything of it is read unbounded: a GNU long name
/// (at most [`MAX_NAME`] bytes, one per entry) is read into `long_name` and counted in
/// `total`; a PAX header or a long link (which `archive` never writes) is refused unread.
/// `Ok(true)`: it was one (and the next entry follows); `Ok(false)`: an ordinary entry.
fn extension_header<R: Read>(
    entry: &mut tar::Entry<'_, R>,
    long_name: &mut Option<PathBuf>,
    total: &mut u64,
) -> Result<bool, Result<String, std::io::Error>> {
    let kind = entry.header().entry_type();
    let declared = entry.header().size().map_err(Err)?;
    if kind.is_gnu_longname() {
        if declared > MAX_NAME || long_name.is_some() {
            return Err(Ok(format!(
                "a GNU long-name header of {declared} bytes{}; a gearsweep archive's names are at most {MAX_NAME} bytes, one header each",
                if long_name.is_some() { " after another" } else { "" }
            )));
        }
        *total += declared;
        let mut name = Vec::with_capacity(declared as usize);
        entry.take(declared).read_to_end(&mut name).map_err(Err)?;
        while name.last() == Some(&0) {
            name.pop();
        }
        let name = String::from_utf8(name).map_err(|_| Ok("a long name that is not UTF-8".to_string()))?;
        *long_name = Some(PathBuf::from(name));
        return Ok(true);
    }
    if kind.is_gnu_longlink() || kind.is_pax_local_extensions() || kind.is_pax_global_extensions() {
        let what = if kind.is_gnu_longlink() { "a GNU long-link" } else { "a PAX extension" };
        return Err(Ok(format!("{what} header of {declared} bytes; gearsweep archives hold none (refused unread)")));
    }
    Ok(false)
}

/// Removes what unpacks of dead processes left in the temporary directory (a `kill -9`
/// of verify cannot clean up after itself).
fn remove_stale_unpacks() {
    let Ok(rd) = std::fs::read_dir(std::env::temp_dir()) else { return };
    for e in rd.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = n.strip_prefix("gearsweep-unpack-") else { continue };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Unpacks a `.tar.zst` archive made by `gearsweep archive` into a temporary directory:
/// one folder at the top, its first file `manifest.json` (one results directory) or
/// `study.json` (a study), and then only what those record, each entry at most its
/// recorded size, copied in 1 MiB blocks with `stop` polled between them.
pub fn unpack(file: &Path, stop: &dyn Fn() -> Option<i32>) -> Result<Unpacked, UnpackError> {
    let bad = |why: String| UnpackError::Usage(format!("{}: {why}", file.display()));
    let f = std::fs::File::open(file).map_err(|e| bad(format!("cannot read: {e}")))?;
    remove_stale_unpacks();
    let tmp = TempDir::new("unpack")
        .map_err(|e| UnpackError::Storage(format!("{}: cannot create a temporary directory: {e}", file.display())))?;
    let z =
        zstd::stream::read::Decoder::new(std::io::BufReader::new(f)).map_err(|e| bad(format!("not a .tar.zst archive: {e}")))?;
    let mut ar = tar::Archive::new(z);
    let not_ours = |e: std::io::Error| bad(format!("not a .tar.zst archive of gearsweep results ({e})"));
    let mut lay = Layout { top: None, study: None, dirs: BTreeMap::new(), files: BTreeMap::new(), single: false };
    let mut entries = 0usize;
    let mut buf = vec![0u8; 1 << 20];
    let archive_bytes = std::fs::metadata(file).map(|m| m.len()).unwrap_or(0);
    let max_total = archive_bytes.saturating_mul(MAX_RATIO).max(MIN_UNPACK);
    let mut total = 0u64;
    // Raw entries: the tar crate would read a GNU long name or a PAX header whole, of
    // whatever size it declares, before any bound here; so the headers come raw and a
    // long name is read here, bounded, and everything else of the kind refused unread.
    let mut long_name: Option<PathBuf> = None;
    let mut empty = EmptyFolders::default();
    for entry in ar.entries().map_err(not_ours)?.raw(true) {
        if let Some(s) = stop() {
            return Err(UnpackError::Interrupted(s));
        }
        entries += 1;
        if entries > MAX_ENTRIES {
            return Err(bad(format!("more than {MAX_ENTRIES} entries; a gearsweep archive holds far fewer")));
        }
        let mut entry = entry.map_err(not_ours)?;
        let kind = entry.header().entry_type();
        let declared = entry.header().size().map_err(not_ours)?;
        if extension_header(&mut entry, &mut long_name, &mut total).map_err(|w| match w {
            Ok(w) => bad(w),
            Err(e) => not_ours(e),
        })? {
            continue;
        }
        let path = match long_name.take() {
            Some(p) => p,
            None => entry.path().map_err(not_ours)?.into_owned(),
        };
        let shown = clip_path(&path);
        if !(kind.is_file() || kind.is_dir()) {
            return Err(bad(format!(
                "{shown}: an entry that is not a file or directory ({kind:?}); gearsweep archives hold none"
            )));
        }
        let parts = entry_parts(&path).map_err(|w| bad(format!("{shown}: {w}")))?;
        match &lay.top {
            None => lay.top = Some(parts[0].clone()),
            Some(t) if *t != parts[0] => {
                return Err(bad(format!(
                    "{shown}: a second folder at the top (the first is {t}/); a gearsweep archive holds one"
                )))
            }
            Some(_) => {}
        }
        let dest = parts.iter().fold(tmp.path().to_path_buf(), |p, c| p.join(c));
        if kind.is_dir() {
            if parts.len() > 1 && !dir_allowed(&lay, &parts[1..]) {
                return Err(bad(format!("{shown}: a folder the archive's manifest.json does not record; refused")));
            }
            empty.folder(&parts).map_err(bad)?;
            std::fs::create_dir_all(&dest).map_err(|e| disk(file, &dest, e))?;
            continue;
        }
        let size = declared;
        let rel = &parts[1..];
        empty.file(&parts);
        let limit = allowed_size(&mut lay, rel, size).map_err(|w| bad(format!("{shown}: {w}")))?;
        if size > limit {
            return Err(bad(format!("{shown}: {size} bytes, but the archive's records allow at most {limit}; refused")));
        }
        total = total.saturating_add(size);
        if total > max_total {
            return Err(bad(format!(
                "{shown}: the entries so far unpack to {total} bytes, more than {MAX_RATIO} times the archive's {archive_bytes}; gearsweep's Parquet tables hardly compress, so this is refused as a decompression bomb"
            )));
        }
        if let Some(parent) = dest.parent() {
            std::fs::create_dir_all(parent).map_err(|e| disk(file, parent, e))?;
        }
        let keep =
            rel.len() == 1 && (rel[0] == Manifest::FILE || rel[0] == Study::FILE) || rel.len() == 2 && rel[1] == Manifest::FILE;
        let data = copy_entry(&mut entry, &dest, size, keep, &mut buf, stop).map_err(|e| match e {
            Copy::Short(got) => bad(format!("{shown}: cut short ({got} of {size} bytes)")),
            Copy::Read(e) => not_ours(e),
            Copy::Write(e) => disk(file, &dest, e),
            Copy::Stopped(s) => UnpackError::Interrupted(s),
        })?;
        if keep {
            read_index(&mut lay, rel, &data).map_err(|w| bad(format!("{shown}: {w}")))?;
        }
    }
    if long_name.is_some() {
        return Err(bad("ends with a long-name header that names no entry".into()));
    }
    let Some(top) = lay.top.clone() else { return Err(bad("an empty archive".into())) };
    if let Some(f) = empty.pending.iter().next() {
        return Err(bad(format!(
            "{f}/: an empty folder, which no record of the archive covers; gearsweep archive writes a folder only with the files in it"
        )));
    }
    if lay.dirs.is_empty() && lay.study.is_none() {
        return Err(bad("holds no manifest.json; not an archive of a gearsweep results directory".into()));
    }
    if let Some(st) = &lay.study {
        let missing: Vec<&str> =
            st.directories.iter().filter(|d| !lay.dirs.contains_key(&d.name)).map(|d| d.name.as_str()).collect();
        if !missing.is_empty() {
            return Err(bad(format!("study.json lists {} but the archive holds no manifest.json for it", missing.join(", "))));
        }
    }
    Ok(Unpacked { root: tmp.path().join(top), _tmp: tmp, study: lay.study })
}

/// A failure to write the unpacked copy: the disk, named with its cause.
fn disk(file: &Path, at: &Path, e: std::io::Error) -> UnpackError {
    // ENOSPC, EDQUOT: the only causes that freeing space cures
    let full = matches!(e.raw_os_error(), Some(28) | Some(122));
    UnpackError::Storage(format!(
        "{}: cannot unpack into {}: {e}{}",
        file.display(),
        at.display(),
        if full { "; free space there or point TMPDIR at a larger disk" } else { "" }
    ))
}

/// Whether a folder (relative to the top) may exist: a results folder of the study, its
/// plots/ tree, files/ and its folders.
fn dir_allowed(lay: &Layout, rel: &[String]) -> bool {
    if lay.single {
        return rel[0] == ResultsDir::PLOTS;
    }
    let Some(st) = &lay.study else { return false };
    if rel[0] == Study::FILES_DIR {
        let prefix = rel.join("/");
        return lay.files.keys().any(|f| f.starts_with(&format!("{prefix}/")));
    }
    st.directories.iter().any(|d| d.name == rel[0]) && (rel.len() == 1 || rel[1] == ResultsDir::PLOTS)
}

/// The largest size the entry at `rel` (relative to the top) may have, or why it may not
/// be there at all. Recorded files may appear once.
fn allowed_size(lay: &mut Layout, rel: &[String], size: u64) -> Result<u64, String> {
    let name = rel.join("/");
    if rel.is_empty() {
        return Err("a file at the top of the archive; a gearsweep archive holds one folder".into());
    }
    if lay.top.is_some() && lay.dirs.is_empty() && lay.study.is_none() {
        // the index comes first
        return match name.as_str() {
            Manifest::FILE | Study::FILE => Ok(MAX_INDEX),
            _ => Err(format!(
                "the archive's first file is {name}, not manifest.json or study.json; not an archive made by gearsweep archive"
            )),
        };
    }
    let (folder, inner): (String, &[String]) = if lay.single {
        (String::new(), rel)
    } else {
        if name == ResultsDir::PROVENANCE {
            return Ok(16 << 20);
        }
        if rel[0] == Study::FILES_DIR {
            return lay
                .files
                .remove(&name)
                .ok_or_else(|| "a file study.json does not record (or records once); refused".to_string());
        }
        let st = lay.study.as_ref().expect("a study");
        if !st.directories.iter().any(|d| d.name == rel[0]) || rel.len() < 2 {
            return Err("not a directory or file study.json records; refused".into());
        }
        if !lay.dirs.contains_key(&rel[0]) {
            return if rel.len() == 2 && rel[1] == Manifest::FILE {
                Ok(MAX_INDEX)
            } else {
                Err(format!("comes before {}/manifest.json, which gearsweep archive writes first", rel[0]))
            };
        }
        (rel[0].clone(), &rel[1..])
    };
    let a = lay.dirs.get_mut(&folder).expect("its manifest was read");
    let inner_name = inner.join("/");
    if inner[0] == ResultsDir::PLOTS && inner.len() > 1 && is_figure(inner.last().expect("non-empty")) {
        a.figures += size;
        a.figure_files += 1;
        if a.figure_files > MAX_FIGURE_FILES {
            return Err(format!("more than {MAX_FIGURE_FILES} figures under plots/; refused"));
        }
        if a.figures > MAX_FIGURES {
            return Err(format!("the figures under plots/ exceed {} GiB together; refused", MAX_FIGURES >> 30));
        }
        return Ok(MAX_FIGURE);
    }
    if inner_name == ResultsDir::REPORT {
        a.figures += size;
        if a.figures > MAX_FIGURES {
            return Err(format!("the figures under plots/ and the report exceed {} GiB together; refused", MAX_FIGURES >> 30));
        }
        return Ok(MAX_FIGURE);
    }
    if inner_name == ResultsDir::PROVENANCE {
        return a.provenance.take().ok_or_else(|| "PROVENANCE.md twice, or in a folder of a study; refused".to_string());
    }
    a.exact.remove(&inner_name).ok_or_else(|| {
        "not recorded in the archive's manifest.json (nor spec.toml, PROVENANCE.md or a figure under plots/), or recorded once and seen before; refused".to_string()
    })
}

/// Reads an index as it is unpacked: the single archive's manifest, a study's
/// study.json, or a study folder's manifest.
fn read_index(lay: &mut Layout, rel: &[String], data: &[u8]) -> Result<(), String> {
    let text = std::str::from_utf8(data).map_err(|_| "not UTF-8 text".to_string())?;
    let manifest = |t: &str| -> Result<Manifest, String> {
        serde_json::from_str::<Manifest>(t).map_err(|e| format!("not a gearsweep manifest ({e})"))
    };
    match (rel.len(), rel[0].as_str()) {
        (1, Manifest::FILE) if lay.dirs.is_empty() && lay.study.is_none() => {
            lay.single = true;
            lay.dirs.insert(String::new(), Allowed::of(&manifest(text)?, true));
        }
        (1, Study::FILE) if lay.dirs.is_empty() && lay.study.is_none() => {
            let st: Study = serde_json::from_str(text).map_err(|e| format!("not a gearsweep study index ({e})"))?;
            if st.format != Study::FORMAT {
                return Err(format!("format {:?}; this gearsweep reads {:?}", st.format, Study::FORMAT));
            }
            for f in &st.files {
                let ok = f.path.strip_prefix("files/").is_some_and(|r| entry_parts(Path::new(r)).is_ok_and(|p| p.join("/") == r));
                if !ok {
                    return Err(format!("records the file {:?}, which is not a plain path under files/", f.path));
                }
                lay.files.insert(f.path.clone(), f.bytes);
            }
            for d in &st.directories {
                let reserved = [Study::FILES_DIR, Study::FILE, ResultsDir::PROVENANCE].contains(&d.name.as_str());
                if d.name.is_empty() || d.name.contains('/') || reserved || d.name.starts_with('.') {
                    return Err(format!("records the directory {:?}, which is not a plain folder name", d.name));
                }
            }
            lay.study = Some(st);
        }
        (2, d) if rel[1] == Manifest::FILE && lay.study.is_some() && !lay.dirs.contains_key(d) => {
            let m = manifest(text)?;
            let st = lay.study.as_ref().expect("a study");
            let want = st.directories.iter().find(|x| x.name == d).map(|x| x.manifest_sha256.clone()).unwrap_or_default();
            if hex(&Sha256::digest(data)) != want {
                return Err(format!("its SHA-256 is not the one study.json records for {d}/"));
            }
            lay.dirs.insert(d.to_string(), Allowed::of(&m, false));
        }
        _ => return Err("a second index; refused".into()),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::format::header;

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
        let p = archive_with(&[("a/evil", tar::EntryType::Symlink), ("a/manifest.json", tar::EntryType::Regular)]);
        assert!(refused(&p).contains("a/evil: an entry that is not a file or directory"), "{}", refused(&p));
        let p =
            archive_with(&[("a", tar::EntryType::Directory), ("b/x", tar::EntryType::Regular), ("c", tar::EntryType::Directory)]);
        assert!(refused(&p).contains("b/x: a second folder at the top (the first is a/)"), "{}", refused(&p));
        let p = archive_with(&[
            ("a/runs.parquet", tar::EntryType::Regular),
            ("a/x", tar::EntryType::Regular),
            ("a/y", tar::EntryType::Regular),
            ("a/z", tar::EntryType::Regular),
        ]);
        assert!(
            refused(&p).contains("the archive's first file is runs.parquet, not manifest.json or study.json"),
            "{}",
            refused(&p)
        );
        let p = archive_with(&[("a/manifest.json", tar::EntryType::Regular)]);
        assert!(refused(&p).contains("a/manifest.json: not a gearsweep manifest"), "{}", refused(&p));
        let _ = std::fs::remove_file(p);
    }
}
