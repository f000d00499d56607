//! Parameter profiles (`profile = "NAME"`, `--profile NAME`): finding `profiles/NAME.toml`
//! from the spec's directory upward, reading it, and what a spec records of it.

use super::{parse_toml, Ctx, SpecError, PROFILE_FILE_KEYS, PROFILE_VALUES};
use crate::model::Params;
use crate::store::manifest::hex;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use toml::Value;

/// The profile a spec ran under: its name and the values it set (before `[params]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileUse {
    /// the name written in the spec (`profiles/<name>.toml`)
    pub name: String,
    /// (parameter, value) in the profile file's order
    pub values: Vec<(String, f64)>,
    /// the values match the digest their header records (false: a table written before
    /// digests, 2026-12-18, whose values nothing vouches for)
    pub vouched: bool,
}

impl ProfileUse {
    /// The values as `k = v, …` in the file's order (what `plan` and `inspect` print).
    pub fn summary(&self) -> String {
        self.values.iter().map(|(k, x)| format!("{k} = {x}")).collect::<Vec<_>>().join(", ")
    }
}

/// The comment that records the digest of a `[profile_values]` table's values.
pub(super) const VALUES_DIGEST: &str = "# values sha256 ";

/// The SHA-256 of a `[profile_values]` table's values as written: a `k = v` line each.
pub(super) fn values_digest(values: &str) -> String {
    hex(&Sha256::digest(values.as_bytes()))
}

/// A resolved profile's table against the digest its header records: `Ok(true)` when it
/// holds, `Ok(false)` for a table written before digests (2026-12-18), which nothing
/// vouches for; an error naming the hand edit otherwise.
pub(super) fn check_values(ctx: &Ctx, text: &str, name: &str, table: &toml::Table) -> Result<bool, SpecError> {
    let Some(recorded) = text.lines().find_map(|l| l.strip_prefix(VALUES_DIGEST)) else { return Ok(false) };
    let values: String = table.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
    if values_digest(&values) == recorded.trim() {
        return Ok(true);
    }
    Err(ctx.err(format!(
        "[{PROFILE_VALUES}]: its values are not the ones gearsweep wrote for profile \"{name}\" (their digest is not the recorded {VALUES_DIGEST}…): the table was edited by hand, and provenance would credit the edit to the profile file; put changes in [params], or remove the table to resolve the profile again"
    )))
}

pub(super) fn check_profile_name(ctx: &Ctx, name: &str) -> Result<(), SpecError> {
    let ok = !name.is_empty() && name.len() <= 100 && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(ctx.err(format!(
            "profile {name:?}: a profile is named by ASCII letters, digits, '_' and '-' (profiles/<name>.toml), at most 100 of them; not a path"
        )))
    }
}

/// Where a profile name is looked up: `profiles/<name>.toml` and `sweeps/profiles/<name>.toml`
/// in `start` and each directory above it, nearest first. The first file found is the
/// profile; the error lists the directories searched and the profiles they hold.
pub fn find_profile(name: &str, start: &Path) -> Result<PathBuf, String> {
    let start = if start.as_os_str().is_empty() { Path::new(".") } else { start };
    let abs = std::path::absolute(start).unwrap_or_else(|_| start.to_path_buf());
    let mut searched = Vec::new();
    let mut available = Vec::new();
    for dir in abs.ancestors() {
        for sub in ["profiles", "sweeps/profiles"] {
            let d = dir.join(sub);
            let f = d.join(format!("{name}.toml"));
            if f.is_file() {
                return Ok(f);
            }
            if std::fs::symlink_metadata(&f).is_ok_and(|m| m.file_type().is_symlink()) && std::fs::metadata(&f).is_err() {
                return Err(format!(
                    "profile {name:?}: {} is a link to {}, which does not exist; point it at a profile file or remove it",
                    f.display(),
                    std::fs::read_link(&f).map(|t| t.display().to_string()).unwrap_or_else(|_| "nothing readable".into())
                ));
            }
            if let Ok(md) = std::fs::metadata(&f) {
                let what = if md.is_dir() { "a directory" } else { "not a regular file (a FIFO, socket or device)" };
                return Err(format!(
                    "profile {name:?}: {} is {what}; a profile is a TOML file with a [params] table",
                    f.display()
                ));
            }
            if let Ok(rd) = std::fs::read_dir(&d) {
                searched.push(d.display().to_string());
                for e in rd.flatten() {
                    let p = e.path();
                    if p.extension().is_some_and(|x| x == "toml") {
                        if let Some(s) = p.file_stem().and_then(|s| s.to_str()) {
                            available.push(s.to_string());
                        }
                    }
                }
            }
        }
    }
    available.sort();
    available.dedup();
    searched.sort();
    searched.dedup();
    Err(format!(
        "profile {name:?}: no profiles/{name}.toml in {} or any directory above it{}{}",
        abs.display(),
        if searched.is_empty() { String::new() } else { format!(" (profile directories found: {})", searched.join(", ")) },
        if available.is_empty() { String::new() } else { format!("; profiles there: {}", available.join(", ")) }
    ))
}

/// Reads a profile file (`description` and a `[params]` table of MODEL.md section 12
/// parameters) and returns the `[profile_values]` block appended to a spec's text. The
/// block names the profile and the SHA-256 of the file, not its path, so that the spec
/// hash does not depend on where the run was started.
pub fn read_profile(name: &str, path: &Path) -> Result<String, SpecError> {
    let file = path.display().to_string();
    let ctx = Ctx { file: &file };
    let text = std::fs::read_to_string(path).map_err(|e| ctx.err(format!("cannot read the profile file: {e}")))?;
    let doc = parse_toml(&ctx, &text)?;
    for k in doc.keys() {
        if !PROFILE_FILE_KEYS.contains(&k.as_str()) {
            return Err(ctx.unknown("", k, &PROFILE_FILE_KEYS));
        }
    }
    let params = match doc.get("params") {
        Some(Value::Table(t)) => t.clone(),
        Some(v) => return Err(ctx.err(format!("params = {v}: must be a table [params]"))),
        None => return Err(ctx.err("missing [params]: a profile sets MODEL.md section 12 parameters")),
    };
    let mut p = Params::default();
    let mut h = Sha256::new();
    h.update(text.as_bytes());
    let file_sha = hex(&h.finalize());
    let mut values = String::new();
    for (k, v) in &params {
        if !Params::NAMES.contains(&k.as_str()) {
            return Err(ctx.unknown("[params] ", k, Params::NAMES));
        }
        let x = ctx.number(&format!("[params] {k}"), v)?;
        p.set(k, x).map_err(|e| ctx.err(format!("[params] {e}")))?;
        values.push_str(&format!("{k} = {v}\n"));
    }
    // the digest of the values binds them to this header: a hand edit of a value (which
    // provenance would still credit to the profile file) no longer parses
    let block = format!(
        "\n# Written by gearsweep: the values of profile \"{name}\" (profiles/{name}.toml, sha256 {file_sha}),\n\
         # applied after MODEL.md's defaults and before [params] and [grid], which override them.\n\
         {VALUES_DIGEST}{}\n[{PROFILE_VALUES}]\n{values}",
        values_digest(&values)
    );
    p.validate().map_err(|e| ctx.err(format!("[params] {e}")))?;
    match doc.get("description") {
        Some(Value::String(d)) if !d.trim().is_empty() => {}
        Some(v) => return Err(ctx.err(format!("description = {v}: must be a non-empty string saying what the profile is for"))),
        None => {
            return Err(ctx.err(
                "missing description: a profile says what it is for (description = \"…\"), as every profile under sweeps/profiles/ does",
            ))
        }
    }
    Ok(block)
}
