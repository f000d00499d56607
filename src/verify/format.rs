//! The archive format that writing (`archive`) and reading (`unpack`) share: a study's
//! index and the bounds an unpack holds an archive to.

use crate::store::manifest::FileSum;
use serde::{Deserialize, Serialize};

/// The index of a study archive, `STUDY/study.json`, its first file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// always [`Study::FORMAT`]
    pub format: String,
    /// the study's name (the archive's top folder)
    pub name: String,
    /// the results directories, in the order given, each a folder `STUDY/<name>/`
    pub directories: Vec<StudyDir>,
    /// the files the user included, under `STUDY/files/`
    pub files: Vec<FileSum>,
}

/// One results directory of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyDir {
    /// its folder name in the archive
    pub name: String,
    /// the SHA-256 of its manifest.json
    pub manifest_sha256: String,
}

impl Study {
    /// The format string of this version.
    pub const FORMAT: &'static str = "gearsweep study 1";
    /// Its file name.
    pub const FILE: &'static str = "study.json";
    /// The folder of the files the user included.
    pub const FILES_DIR: &'static str = "files";
    /// As pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a study serialises") + "\n"
    }
}

/// The largest manifest.json or study.json an unpack accepts.
pub const MAX_INDEX: u64 = 64 << 20;
/// The largest figure under `plots/`.
pub const MAX_FIGURE: u64 = 256 << 20;
/// All figures of one directory together.
pub const MAX_FIGURES: u64 = 2 << 30;
/// Figure files under one directory's `plots/`.
pub const MAX_FIGURE_FILES: usize = 10_000;
/// Entries in one archive.
pub const MAX_ENTRIES: usize = 1_000_000;
/// An archive unpacks to at most this many times its own size (or [`MIN_UNPACK`]): its
/// tables are zstd-compressed Parquet already, which zstd shrinks by a few per cent, so a
/// far higher ratio is a decompression bomb, not results.
pub const MAX_RATIO: u64 = 50;
/// The unpacked size any archive may reach whatever its own size.
pub const MIN_UNPACK: u64 = 64 << 20;

/// The header of every entry: fixed owner and time, so the same inputs give the same bytes.
pub fn header(size: u64, mode: u32, kind: tar::EntryType) -> tar::Header {
    let mut h = tar::Header::new_gnu();
    h.set_size(size);
    h.set_mode(mode);
    h.set_mtime(0);
    h.set_uid(0);
    h.set_gid(0);
    h.set_entry_type(kind);
    h
}
