//! Sweep specifications (`sweeps/*.toml`): parsed raw, then validated into one
//! [`Spec`] before any work starts. Every error names the file, the key and the value
//! and says what is allowed.

mod continuation;
mod grid;
mod profile;
mod refine;

use crate::job::{Outputs, System};
use crate::model::params::{did_you_mean, SetError};
use crate::model::{Params, RunSettings};
use crate::store::manifest::hex;
pub use continuation::{ContinueFrom, ContinueSpec, CONTINUE_KEYS, MAX_SWITCH};
pub use grid::{initial_index, is_run_axis, tidy, Axis, INITIAL_PREFIX, RUN_AXES, ZETA_AXIS};
use grid::{is_initial, parse_grid};
pub use profile::ProfileUse;
use profile::{check_profile_name, find_profile, read_profile};
pub use refine::{OnRule, Refine, DEFAULT_ON, DEFAULT_ON_FLOQUET, MAX_LEVELS};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// A bad spec: exit code 2.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {message}")]
pub struct SpecError {
    /// the spec file
    pub file: String,
    /// what is wrong and what is allowed
    pub message: String,
}

/// A validated sweep specification.
#[derive(Debug, Clone)]
pub struct Spec {
    /// the file it was read from
    pub path: PathBuf,
    /// the spec's name (the default results directory)
    pub name: String,
    /// the pipeline
    pub system: System,
    /// one line saying what it is for
    pub description: Option<String>,
    /// defaults with `[params]` applied
    pub params: Params,
    /// run settings shared by every job
    pub run: RunSettings,
    /// start each job of a chain from the previous job's final state
    pub seed_from_previous: bool,
    /// `[run] direction = "both"`: each chain runs the first axis as listed and again
    /// reversed (an up- and a down-sweep, for hysteresis)
    pub both_directions: bool,
    /// the grid axes, first slowest
    pub axes: Vec<Axis>,
    /// which reductions to keep
    pub outputs: Outputs,
    /// the spec file's text, verbatim
    pub text: String,
    /// [`text_hash`] of the text: SHA-256 of the plan order and the text, hex
    pub hash: String,
    /// the parameter profile the spec names (`profile = "paper"`), with its values
    pub profile: Option<ProfileUse>,
    /// `[refine]`: halve intervals or cells of the leading range axes where neighbours
    /// disagree
    pub refine: Option<Refine>,
    /// `[system_i]`: the parameters System I runs at instead of the job's (a reference
    /// point), so that every job's System II or III gets one System I outcome; empty
    /// without the table (every job runs its own System I)
    pub system_i_at: Vec<(String, f64)>,
    /// `[continue]`: each job (or each chain's last) follows the orbit it ended on
    pub continuation: Option<ContinueSpec>,
}

const TOP_KEYS: [&str; 12] = [
    "name",
    "system",
    "description",
    "profile",
    PROFILE_VALUES,
    "params",
    "run",
    "grid",
    "outputs",
    "refine",
    SYSTEM_I_KEY,
    "continue",
];

/// The table naming System I's reference point (see [`Spec::system_i_at`]).
pub const SYSTEM_I_KEY: &str = "system_i";

/// Parameters `[system_i]` may not set: the scales the handed-over tables are measured
/// in (wear in b_c, compliance in k_hm's), and the fields checked together with others.
const SYSTEM_I_REFUSED: [&str; 2] = ["b_c", "k_hm"];

/// The top-level key naming a parameter profile: `profile = "paper"` reads
/// `profiles/paper.toml` (see [`find_profile`]).
pub const PROFILE_KEY: &str = "profile";

/// The table gearsweep appends to a spec's text when it resolves its profile: the
/// profile's values, so that the stored spec (manifest, Parquet metadata, Slurm copy)
/// holds them, its hash changes with them, and `verify` needs no profile file.
pub const PROFILE_VALUES: &str = "profile_values";

const PROFILE_FILE_KEYS: [&str; 2] = ["description", "params"];

const OUTPUT_KEYS: [&str; 8] =
    ["floquet", "lyapunov", "lyapunov_spectrum", "poincare", "spectrum", "spectrum_max", "tables", "trajectory"];

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, message: impl Into<String>) -> SpecError {
        SpecError { file: self.file.to_string(), message: message.into() }
    }
    fn unknown(&self, section: &str, key: &str, allowed: &[&str]) -> SpecError {
        let hint = did_you_mean(key, allowed.iter().copied());
        self.err(format!("unknown key {section}{key}{hint}; allowed: {}", allowed.join(", ")))
    }
    fn number(&self, key: &str, v: &Value) -> Result<f64, SpecError> {
        let x = match v {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            other => return Err(self.err(format!("{key} = {other}: must be a number"))),
        };
        if !x.is_finite() {
            return Err(self.err(format!("{key} = {x}: must be a finite number")));
        }
        Ok(x)
    }
}

/// How a spec's text maps to job ids. Part of the spec hash, so that `--resume` and
/// `merge` refuse results whose ids meant other grid points. v2: axes in file order
/// (v1, before 2026-12-13, took them in alphabetical order).
pub const PLAN_ORDER: &str = "gearsweep plan order v2: axes in file order, first slowest";

/// `name`, `system` and `description`.
fn parse_header(ctx: &Ctx, doc: &Table) -> Result<(String, System, Option<String>), SpecError> {
    let name = match doc.get("name") {
            Some(Value::String(s))
                if !s.is_empty()
                    && s.len() <= 200
                    && !s.contains(['/', '\\'])
                    && !s.chars().any(char::is_control)
                    && s != "."
                    && s != ".." =>
            {
                s.clone()
            }
            Some(v) => {
                return Err(ctx.err(format!(
                    "name = {}: must be a non-empty string of at most 200 characters without '/', '\\' or control characters (it names results/<name>/)",
                    match v {
                        Value::String(s) => format!("{s:?}"),
                        other => other.to_string(),
                    }
                )))
            }
            None => return Err(ctx.err("missing key name (the results directory results/<name>/)")),
        };
    let system = match doc.get("system") {
        Some(Value::String(s)) => {
            System::parse(s).ok_or_else(|| ctx.err(format!("system = {s:?}: allowed: \"I\", \"II\", \"III\"")))?
        }
        Some(v) => return Err(ctx.err(format!("system = {v}: allowed: \"I\", \"II\", \"III\""))),
        None => return Err(ctx.err("missing key system (\"I\", \"II\" or \"III\")")),
    };
    let description = match doc.get("description") {
        Some(Value::String(s)) => Some(s.clone()),
        Some(v) => return Err(ctx.err(format!("description = {v}: must be a string"))),
        None => None,
    };
    Ok((name, system, description))
}

/// `[run]`: the run settings (into `params` and `run`), `seed_from_previous` and `direction`.
fn parse_run(ctx: &Ctx, rtab: &Table, params: &mut Params, run: &mut RunSettings) -> Result<(bool, bool), SpecError> {
    let mut seed_from_previous = false;
    let mut both_directions = false;
    let mut run_keys: Vec<&str> = RunSettings::NAMES.to_vec();
    run_keys.extend(["seed_from_previous", "direction"]);
    for (k, v) in rtab {
        if k == "seed_from_previous" {
            seed_from_previous =
                v.as_bool().ok_or_else(|| ctx.err(format!("[run] seed_from_previous = {v}: must be true or false")))?;
            continue;
        }
        if k == "direction" {
            both_directions = match v.as_str() {
                Some("listed") => false,
                Some("both") => true,
                _ => {
                    return Err(ctx.err(format!(
                        "[run] direction = {v}: allowed: \"listed\" (the first axis in its order) or \"both\" \
                             (as listed, then reversed); for a down-sweep alone write a descending axis \
                             {{ from = 4.0, to = 0.5, step = -0.01 }}"
                    )))
                }
            };
            continue;
        }
        if !RunSettings::NAMES.contains(&k.as_str()) {
            return Err(ctx.unknown("[run] ", k, &run_keys));
        }
        let x = ctx.number(&format!("[run] {k}"), v)?;
        set_param(ctx, params, run, "[run] ", k, x)?;
    }
    Ok((seed_from_previous, both_directions))
}

/// `[outputs]`.
fn parse_outputs(ctx: &Ctx, tab: &Table) -> Result<Outputs, SpecError> {
    let mut outputs = Outputs::default();
    for (k, v) in tab {
        let key = format!("[outputs] {k}");
        let as_bool = || v.as_bool().ok_or_else(|| ctx.err(format!("{key} = {v}: must be true or false")));
        let as_count = |max: u32| -> Result<u32, SpecError> {
            match v {
                Value::Integer(i) if *i >= 0 && *i <= max as i64 => Ok(*i as u32),
                _ => Err(ctx.err(format!("{key} = {v}: must be a whole number in [0, {max}]"))),
            }
        };
        match k.as_str() {
            "lyapunov" => outputs.lyapunov = as_bool()?,
            "poincare" => outputs.poincare = as_bool()?,
            "spectrum" => outputs.spectrum = as_bool()?,
            "tables" => outputs.tables = as_bool()?,
            "floquet" => outputs.floquet = as_bool()?,
            "lyapunov_spectrum" => outputs.lyapunov_spectrum = as_count(18)?,
            "trajectory" => outputs.trajectory = as_count(1 << 16)?,
            "spectrum_max" => {
                let x = ctx.number(&key, v)?;
                if x <= 0.0 {
                    return Err(ctx.err(format!("{key} = {x}: must be > 0")));
                }
                outputs.spectrum_max = x;
            }
            _ => return Err(ctx.unknown("[outputs] ", k, &OUTPUT_KEYS)),
        }
    }
    Ok(outputs)
}

/// `[system_i]`: parameter values System I runs at in every job. Refused for a System I
/// spec (whose System I is the system under study), for the scales of the tables System I
/// hands over and for the fields checked together with others; each value must be one
/// the model allows on its own.
fn parse_system_i(ctx: &Ctx, tab: &Table, system: System) -> Result<Vec<(String, f64)>, SpecError> {
    if tab.is_empty() {
        return Ok(Vec::new());
    }
    if system == System::I {
        return Err(ctx.err(format!(
            "[{SYSTEM_I_KEY}] sets the point System I runs at for a System II or III sweep; with system = \"I\" System I is the system under study: sweep it in [grid] instead"
        )));
    }
    let mut at = Vec::new();
    for (k, v) in tab {
        if !Params::NAMES.contains(&k.as_str()) {
            return Err(ctx.unknown(&format!("[{SYSTEM_I_KEY}] "), k, Params::NAMES));
        }
        if SYSTEM_I_REFUSED.contains(&k.as_str()) || Params::CROSS_FIELDS.contains(&k.as_str()) {
            return Err(ctx.err(format!(
                "[{SYSTEM_I_KEY}] {k}: not allowed; System I's tables are handed over in units of b_c and k_hm, and {} are checked together with other fields, so these must be the job's own (allowed: the other parameters, e.g. Omega, D, mu_m, zeta_h)",
                Params::CROSS_FIELDS.join(", ")
            )));
        }
        let x = ctx.number(&format!("[{SYSTEM_I_KEY}] {k}"), v)?;
        // the allowed fields are checked each on its own: against the defaults (which
        // pass), any failure is this value's, whatever [params] and the axes hold
        let mut p = Params::default();
        p.set(k, x).map_err(|e| ctx.err(format!("[{SYSTEM_I_KEY}] {e}")))?;
        p.validate().map_err(|e| ctx.err(format!("[{SYSTEM_I_KEY}] {e}")))?;
        at.push((k.clone(), x));
    }
    Ok(at)
}

/// The spec hash: SHA-256 (hex) of [`PLAN_ORDER`], a newline and the spec text.
pub fn text_hash(text: &str) -> String {
    let mut h = Sha256::new();
    h.update(PLAN_ORDER.as_bytes());
    h.update(b"\n");
    h.update(text.as_bytes());
    hex(&h.finalize())
}

fn set_param(ctx: &Ctx, params: &mut Params, run: &mut RunSettings, section: &str, name: &str, x: f64) -> Result<(), SpecError> {
    let r = if Params::NAMES.contains(&name) {
        params.set(name, x)
    } else if RunSettings::NAMES.contains(&name) && section == "[run] " {
        run.set(name, x)
    } else {
        Err(SetError::Unknown)
    };
    r.map_err(|e| ctx.err(format!("{section}{e}")))
}

impl Spec {
    /// Reads and validates a spec file.
    pub fn load(path: &Path) -> Result<Spec, SpecError> {
        Spec::load_with_profile(path, None)
    }

    /// Reads and validates a spec file, run under the parameter profile `profile` when
    /// given (as if the spec began with `profile = "<name>"`; a spec that names its own
    /// profile is refused, so that one run never mixes two).
    pub fn load_with_profile(path: &Path, profile: Option<&str>) -> Result<Spec, SpecError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SpecError { file: file.clone(), message: format!("cannot read the spec file: {e}") })?;
        let Some(name) = profile else { return Spec::parse(path, &text) };
        let ctx = Ctx { file: &file };
        let doc = parse_toml(&ctx, &text)?;
        if let Some(v) = doc.get(PROFILE_KEY) {
            return Err(ctx.err(format!(
                "--profile {name}: the spec names its own profile = {v}; remove one of the two (a run uses one profile)"
            )));
        }
        if doc.contains_key(PROFILE_VALUES) {
            return Err(ctx.err(format!("--profile {name}: the spec already holds [{PROFILE_VALUES}] (a resolved profile)")));
        }
        check_profile_name(&ctx, name)?;
        Spec::parse(path, &format!("{PROFILE_KEY} = {}\n{text}", Value::String(name.to_string())))
    }

    /// Validates a spec from its text (`path` names it in messages). A spec naming a
    /// profile without its `[profile_values]` has the profile file found from `path`'s
    /// directory ([`find_profile`]) and its values appended to the text first.
    pub fn parse(path: &Path, text: &str) -> Result<Spec, SpecError> {
        let file = path.display().to_string();
        let ctx = Ctx { file: &file };
        let doc = parse_toml(&ctx, text)?;
        for k in doc.keys() {
            if !TOP_KEYS.contains(&k.as_str()) {
                return Err(ctx.unknown("", k, &TOP_KEYS));
            }
        }
        let profile_name = match doc.get(PROFILE_KEY) {
            None => None,
            Some(Value::String(s)) => {
                check_profile_name(&ctx, s)?;
                Some(s.clone())
            }
            Some(v) => return Err(ctx.err(format!("{PROFILE_KEY} = {v}: must be a profile name (a string, e.g. \"paper\")"))),
        };
        let profile_tab = match (doc.get(PROFILE_VALUES), &profile_name) {
            (None, None) => None,
            (None, Some(name)) => {
                let start = path.parent().map(Path::to_path_buf).unwrap_or_default();
                let found = find_profile(name, &start).map_err(|m| ctx.err(m))?;
                let block = read_profile(name, &found)?;
                let sep = if text.ends_with('\n') || text.is_empty() { "" } else { "\n" };
                return Spec::parse(path, &format!("{text}{sep}{block}"));
            }
            (Some(Value::Table(t)), Some(name)) => Some((t.clone(), profile::check_values(&ctx, text, name, t)?)),
            (Some(_), Some(_)) => return Err(ctx.err(format!("{PROFILE_VALUES} must be a table [{PROFILE_VALUES}]"))),
            (Some(_), None) => {
                return Err(ctx.err(format!(
                    "[{PROFILE_VALUES}] without {PROFILE_KEY} = \"<name>\": gearsweep writes that table when it resolves a profile; name the profile instead"
                )))
            }
        };
        let (name, system, description) = parse_header(&ctx, &doc)?;
        let section = |key: &str| -> Result<Table, SpecError> {
            match doc.get(key) {
                None => Ok(Table::new()),
                Some(Value::Table(t)) => Ok(t.clone()),
                Some(v) => Err(ctx.err(format!("{key} = {v}: must be a table [{key}]"))),
            }
        };
        let mut params = Params::default();
        let mut run = RunSettings::default();
        let mut profile = None;
        if let (Some((t, vouched)), Some(name)) = (&profile_tab, profile_name) {
            let mut values = Vec::new();
            for (k, v) in t {
                if !Params::NAMES.contains(&k.as_str()) {
                    return Err(ctx.unknown(&format!("[{PROFILE_VALUES}] "), k, Params::NAMES));
                }
                let x = ctx.number(&format!("[{PROFILE_VALUES}] {k}"), v)?;
                set_param(&ctx, &mut params, &mut run, &format!("[{PROFILE_VALUES}] "), k, x)?;
                values.push((k.clone(), x));
            }
            profile = Some(ProfileUse { name, values, vouched: *vouched });
        }
        let ptab = section("params")?;
        for (k, v) in &ptab {
            if !Params::NAMES.contains(&k.as_str()) {
                return Err(ctx.unknown("[params] ", k, Params::NAMES));
            }
            let x = ctx.number(&format!("[params] {k}"), v)?;
            set_param(&ctx, &mut params, &mut run, "[params] ", k, x)?;
        }
        let rtab = section("run")?;
        let (seed_from_previous, both_directions) = parse_run(&ctx, &rtab, &mut params, &mut run)?;
        let outputs = parse_outputs(&ctx, &section("outputs")?)?;
        let axes = parse_grid(&ctx, &section("grid")?, &ptab, &rtab)?;
        let refine = match doc.get("refine") {
            None => None,
            Some(_) => Some(refine::parse_refine(&ctx, &section("refine")?, &axes, outputs.floquet)?),
        };
        let system_i_at = parse_system_i(&ctx, &section(SYSTEM_I_KEY)?, system)?;
        let continuation = match doc.get("continue") {
            None => None,
            Some(_) => Some(continuation::parse_continue(
                &ctx,
                &section("continue")?,
                system,
                &axes,
                &params,
                seed_from_previous,
                refine.is_some(),
                !system_i_at.is_empty(),
            )?),
        };
        let spec = Spec {
            path: path.to_path_buf(),
            name,
            system,
            description,
            params,
            run,
            seed_from_previous,
            both_directions,
            axes,
            outputs,
            text: text.to_string(),
            hash: text_hash(text),
            profile,
            refine,
            system_i_at,
            continuation,
        };
        spec.check_together(&ctx)?;
        // The fixed part must be valid on its own (an axis may still fix a bad default).
        spec.check_fixed(&ctx)?;
        Ok(spec)
    }

    /// What the tables allow only together: a chain's direction, initial-condition axes,
    /// the trajectory against the step count.
    fn check_together(&self, ctx: &Ctx) -> Result<(), SpecError> {
        let Spec { both_directions, seed_from_previous, axes, outputs, run, .. } = self;
        let (both_directions, seed_from_previous) = (*both_directions, *seed_from_previous);
        if both_directions && !seed_from_previous {
            return Err(ctx.err(
                "[run] direction = \"both\" runs a seed_from_previous chain up and down the first axis: set [run] seed_from_previous = true (without it both directions are the same jobs)",
            ));
        }
        if both_directions && axes.is_empty() {
            return Err(ctx.err("[run] direction = \"both\" needs a [grid] axis to walk up and down"));
        }
        if let Some(a) = axes.first().filter(|a| seed_from_previous && a.columns.iter().any(|(n, _)| is_initial(n))) {
            return Err(ctx.err(format!(
                "[grid] {}: an initial-condition axis cannot be the seed_from_previous chain's (first) axis, whose jobs start from the previous job's final state; put a parameter axis first",
                a.label
            )));
        }
        if let Some(a) = axes.iter().find(|a| a.columns.iter().any(|(n, _)| is_initial(n))) {
            if !outputs.poincare {
                return Err(ctx.err(format!(
                    "[grid] {}: an initial-condition axis makes a basin map, whose attractor column compares the recorded Poincaré sets: set [outputs] poincare = true",
                    a.label
                )));
            }
        }
        if outputs.trajectory > run.steps_per_period {
            return Err(ctx.err(format!(
                "[outputs] trajectory = {}: at most steps_per_period = {} samples per period",
                outputs.trajectory, run.steps_per_period
            )));
        }
        Ok(())
    }

    fn check_fixed(&self, ctx: &Ctx) -> Result<(), SpecError> {
        let swept: Vec<&str> = self.axes.iter().flat_map(|a| a.columns.iter().map(|c| c.0.as_str())).collect();
        let cross_swept = swept.iter().any(|n| Params::CROSS_FIELDS.contains(n));
        if let Err(e) = self.params.validate() {
            // a field checked together with a swept one is checked per combination (plan)
            let cross = cross_swept && Params::CROSS_FIELDS.contains(&e.name);
            if !swept.contains(&e.name) && !cross {
                return Err(ctx.err(format!("[params] {e}")));
            }
        }
        Ok(())
    }
}

fn parse_toml(ctx: &Ctx, text: &str) -> Result<Table, SpecError> {
    toml::from_str(text).map_err(|e| {
        // One line: the parser's message and where, without its source excerpt.
        let where_ = e.span().map(|s| {
            let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
            format!(" at line {line}")
        });
        ctx.err(format!("malformed TOML{}: {}", where_.unwrap_or_default(), e.message().trim()))
    })
}
