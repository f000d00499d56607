//! Sweeps: specs (TOML), plans (grid → jobs), the rayon executor with resumable parts,
//! shards and merge.

pub mod execute;
pub mod plan;
pub mod slurm;
pub mod spec;

/// Version of the model the engine implements (the MODEL.md it was checked against).
pub const MODEL_VERSION: &str = "MODEL.md sections 1-12 (shared/golden as of 2026-12)";

/// Key-value metadata written into every table and the manifest.
pub fn metadata(spec: &spec::Spec) -> Vec<(String, String)> {
    vec![
        ("engine_version".into(), env!("CARGO_PKG_VERSION").into()),
        ("git_commit".into(), env!("GEARSWEEP_GIT_COMMIT").into()),
        ("model_version".into(), MODEL_VERSION.into()),
        ("spec_name".into(), spec.name.clone()),
        ("spec_hash".into(), spec.hash.clone()),
        ("spec_toml".into(), spec.text.clone()),
    ]
}
