//! Parameters of the model (MODEL.md section 12) and run settings (sections 10 and 12).
//!
//! Every knob and physical constant is one field of [`Params`], named exactly as
//! in MODEL.md and `shared/golden/*.json`, with its section 12 default. Run settings
//! (step count, period counts, table size, seed) are [`RunSettings`]. Both are
//! serde structs that reject unknown keys, and both can be read and written by
//! name as `f64` (the form a sweep axis or `--set NAME=VALUE` gives).

use serde::{Deserialize, Serialize};

/// Why a value could not be set by name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetError {
    /// No field of that name.
    #[error("unknown name")]
    Unknown,
    /// The field is an integer and the value is not a non-negative whole number in range.
    #[error("{name} = {value}: {name} must be a non-negative whole number")]
    NotInteger {
        /// the field
        name: String,
        /// the value given
        value: f64,
    },
    /// NaN or infinite.
    #[error("{name} = {value}: must be a finite number")]
    NotFinite {
        /// the field
        name: String,
        /// the value given
        value: f64,
    },
}

/// Conversion of a by-name `f64` value into a field's own type.
pub trait FromF64: Sized {
    fn from_f64(name: &str, v: f64) -> Result<Self, SetError>;
}

impl FromF64 for f64 {
    fn from_f64(name: &str, v: f64) -> Result<Self, SetError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(SetError::NotFinite { name: name.into(), value: v })
        }
    }
}

macro_rules! int_from_f64 {
    ($($t:ty),*) => {$(
        impl FromF64 for $t {
            fn from_f64(name: &str, v: f64) -> Result<Self, SetError> {
                if !v.is_finite() {
                    return Err(SetError::NotFinite { name: name.into(), value: v });
                }
                if v < 0.0 || v.fract() != 0.0 || v > <$t>::MAX as f64 {
                    return Err(SetError::NotInteger { name: name.into(), value: v });
                }
                Ok(v as $t)
            }
        }
    )*};
}
int_from_f64!(u32, u64);

/// One struct of named, documented, defaulted fields that can be read and set by name.
macro_rules! named_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( #[doc = $doc:literal] $field:ident : $ty:ty = $default:expr, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        #[allow(non_snake_case)]
        pub struct $name {
            $( #[doc = $doc] pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }

        impl $name {
            /// Every field name, in declaration order.
            pub const NAMES: &'static [&'static str] = &[ $( stringify!($field), )* ];
            /// One-line description of every field, in declaration order.
            pub const DOCS: &'static [&'static str] = &[ $( $doc, )* ];

            /// The value of a field as `f64`, or `None` for an unknown name.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    $( stringify!($field) => Some(self.$field as f64), )*
                    _ => None,
                }
            }

            /// Sets a field from an `f64` (integers must be whole numbers).
            pub fn set(&mut self, name: &str, value: f64) -> Result<(), SetError> {
                match name {
                    $( stringify!($field) => {
                        self.$field = <$ty as FromF64>::from_f64(name, value)?;
                        Ok(())
                    } )*
                    _ => Err(SetError::Unknown),
                }
            }
        }
    };
}

named_struct! {
    /// Dimensionless knobs and the physical set of MODEL.md section 12 (SI units).
    pub struct Params {
        /// relative speed: dimensionless mesh frequency Ω = ω_h/ω_n (section 2)
        Omega: f64 = 1.5,
        /// fractal dimension of the backlash, 1 < D < 2 (section 4)
        D: f64 = 1.5,
        /// tooth friction coefficient of the dynamic model (section 6)
        mu: f64 = 0.3,
        /// tooth friction coefficient of the flash temperature (section 7)
        mu_m: f64 = 0.06,
        /// shaft coupling stiffness k_s/k_hm (section 6)
        k_i: f64 = 1.0,
        /// mesh damping ratio ζ_h (section 4)
        zeta_h: f64 = 0.01,
        /// shaft 1 damping ratio ζ1 (section 6)
        zeta_1: f64 = 0.01,
        /// shaft 2 damping ratio ζ2 (section 6)
        zeta_2: f64 = 0.01,
        /// pinion support damping ratio ζp (section 6)
        zeta_p: f64 = 0.01,
        /// gear support damping ratio ζg (section 6)
        zeta_g: f64 = 0.01,
        /// pinion unbalance eccentricity (dimensionless, section 6)
        e_p: f64 = 0.01,
        /// gear unbalance eccentricity (dimensionless, section 6)
        e_g: f64 = 0.01,
        /// static transmission error amplitude ē (section 1)
        e: f64 = 0.1,
        /// mean load F_m (dimensionless, section 6)
        F_m: f64 = 0.105,
        /// load fluctuation amplitude F_a (dimensionless, section 6)
        F_a: f64 = 0.01,
        /// mesh stiffness variation κ (section 4)
        kappa: f64 = 0.2,
        /// stiffness phase φ_h (rad, section 4)
        phi_h: f64 = 0.0,
        /// transmission-error phase φ_e (rad, section 1)
        phi_e: f64 = 0.0,
        /// nominal half backlash b̄0 (units of b_c, section 4)
        b0: f64 = 1.0,
        /// fractal characteristic parameter Ḡ (section 4)
        G: f64 = 1e-4,
        /// fractal spatial frequency γ (section 4)
        gamma: f64 = 1.5,
        /// highest fractal term index N_f (N_f + 1 terms, section 4)
        N_f: u32 = 8,
        /// gravity ḡ = g/(b_c·ω_n²) along −y (section 6)
        g_bar: f64 = 0.0,
        /// module m (m, section 3)
        module: f64 = 0.003,
        /// pinion tooth count z_p (section 3)
        z_p: u32 = 30,
        /// gear tooth count z_g (section 3)
        z_g: u32 = 45,
        /// pressure angle α (degrees, section 3)
        alpha_deg: f64 = 20.0,
        /// face width b (m, section 2)
        face: f64 = 0.02,
        /// mean mesh stiffness k_hm (N/m, section 2)
        k_hm: f64 = 2.4e8,
        /// length scale b_c = nominal half backlash (m, section 2)
        b_c: f64 = 1e-4,
        /// journal 1 mass (kg, section 2)
        m1: f64 = 1.0,
        /// journal 2 mass (kg, section 2)
        m2: f64 = 1.0,
        /// bearing radius R (m, section 5)
        R: f64 = 0.03,
        /// bearing length L (m, section 5)
        L: f64 = 0.024,
        /// bearing radial clearance c_b (m, section 5)
        c_b: f64 = 5e-5,
        /// oil viscosity μ_oil (Pa·s, section 5)
        mu_oil: f64 = 0.04,
        /// Young's modulus E (Pa, section 7)
        E: f64 = 206e9,
        /// Poisson's ratio ν (section 7)
        nu: f64 = 0.3,
        /// density ρ_s (kg/m³, sections 2 and 7)
        rho: f64 = 7850.0,
        /// specific heat c_h (J/(kg·K), section 7)
        c_heat: f64 = 460.0,
        /// thermal conductivity g_t (W/(m·K), section 7)
        g_t: f64 = 46.0,
        /// thermal expansion coefficient λ_f (1/K, section 7)
        lam_f: f64 = 1.2e-5,
        /// flash temperature coefficient u_f (section 7)
        u_f: f64 = 1.11,
        /// bulk temperature rise Δ_M (K, section 7)
        dT_M: f64 = 30.0,
        /// shaft temperature rise Δ_0 (K, section 7)
        dT_0: f64 = 20.0,
        /// shaft radius r_0 (m, section 7)
        r_0: f64 = 0.02,
        /// Archard wear coefficient k_w (m²/N, section 8)
        k_w: f64 = 5e-16,
        /// meshing cycles of the initial wear N_initial (section 8)
        N_initial: f64 = 1e6,
    }
}

named_struct! {
    /// Run settings of MODEL.md sections 10 and 12.
    pub struct RunSettings {
        /// RK4 steps per mesh period N_s (a multiple of 2·N_w, section 10)
        steps_per_period: u32 = 256,
        /// periods of System I; its last ones are the sampled period(s) (section 10)
        sample_period: u32 = 2716,
        /// periods of System I binned and averaged, ending at sample_period (section 10)
        sample_average: u32 = 1,
        /// System II transient periods (section 10)
        transient: u32 = 200,
        /// System II recorded periods (section 10)
        record: u32 = 200,
        /// System III rounds of one mesh period each (section 10)
        rounds: u32 = 150,
        /// System III rounds that feed no reduction (section 10)
        discard_rounds: u32 = 50,
        /// meshing cycles each System III round adds to the dynamic wear (section 10)
        cycles_per_round: f64 = 1.0,
        /// bins of the mesh-phase tables N_w (section 9)
        N_w: u32 = 64,
        /// seed of the Lyapunov tangent vector generator (section 11)
        lyapunov_seed: u64 = 1,
        /// largest period n the motion classifier looks for
        max_period: u32 = 32,
        /// largest distance between Poincaré points n periods apart of an nT-periodic response (state units: b_c, c_b, per τ)
        motion_tol: f64 = MOTION_TOL,
        /// top Lyapunov exponent above which a response counts as chaotic (1/τ)
        lyapunov_tol: f64 = LYAPUNOV_TOL,
        /// [outputs] floquet: the longest orbit map (mesh periods) taken whole; a longer orbit gets the backlash's exact part, checked on a second window (section 6)
        floquet_periods: u32 = 1024,
        /// System II: the most further records a row runs while its record's two halves disagree, each after the last (0: judge the first record alone)
        settle_extend: u32 = 0,
    }
}

/// A parameter value outside what the model allows.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} = {value}: {allowed}")]
pub struct InvalidValue {
    pub name: &'static str,
    pub value: f64,
    pub allowed: &'static str,
}

fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), InvalidValue> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(InvalidValue { name, value, allowed })
    }
}

impl Params {
    /// Checks every value against the range the model is defined on.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let p = self;
        for (i, name) in Self::NAMES.iter().enumerate() {
            let v = p.get(name).unwrap_or(f64::NAN);
            if !v.is_finite() {
                return Err(InvalidValue { name: Self::NAMES[i], value: v, allowed: "must be a finite number" });
            }
        }
        check("Omega", p.Omega, p.Omega > 0.0, "must be > 0")?;
        check("D", p.D, p.D > 1.0 && p.D < 2.0, "must lie in (1, 2)")?;
        check("mu", p.mu, (0.0..1.0).contains(&p.mu), "must lie in [0, 1)")?;
        check("mu_m", p.mu_m, (0.0..1.0).contains(&p.mu_m), "must lie in [0, 1)")?;
        for (name, v) in [
            ("k_i", p.k_i),
            ("zeta_h", p.zeta_h),
            ("zeta_1", p.zeta_1),
            ("zeta_2", p.zeta_2),
            ("zeta_p", p.zeta_p),
            ("zeta_g", p.zeta_g),
            ("kappa", p.kappa),
            ("G", p.G),
            ("mu_oil", p.mu_oil),
            ("k_w", p.k_w),
            ("N_initial", p.N_initial),
            ("e_p", p.e_p),
            ("e_g", p.e_g),
            ("b0", p.b0),
        ] {
            check(name, v, v >= 0.0, "must be >= 0")?;
        }
        check("kappa", p.kappa, p.kappa < 1.0, "must be < 1 (the stiffness 1 + κ·cos must stay positive)")?;
        check("gamma", p.gamma, p.gamma > 1.0, "must be > 1")?;
        for (name, v) in [
            ("module", p.module),
            ("face", p.face),
            ("k_hm", p.k_hm),
            ("b_c", p.b_c),
            ("m1", p.m1),
            ("m2", p.m2),
            ("R", p.R),
            ("L", p.L),
            ("c_b", p.c_b),
            ("E", p.E),
            ("rho", p.rho),
            ("c_heat", p.c_heat),
            ("g_t", p.g_t),
            ("r_0", p.r_0),
        ] {
            check(name, v, v > 0.0, "must be > 0")?;
        }
        check("nu", p.nu, p.nu > 0.0 && p.nu < 0.5, "must lie in (0, 0.5)")?;
        check("alpha_deg", p.alpha_deg, p.alpha_deg > 0.0 && p.alpha_deg < 45.0, "must lie in (0, 45) degrees")?;
        check("z_p", p.z_p as f64, p.z_p >= 5 && p.z_p <= MAX_TEETH, "must be a whole number in [5, 10000]")?;
        check("z_g", p.z_g as f64, p.z_g >= 5 && p.z_g <= MAX_TEETH, "must be a whole number in [5, 10000]")?;
        self.validate_geometry()
    }

    /// The checks of [`Params::validate`] that involve more than one field: a grid must
    /// check them on every combination of the axes that set [`Params::CROSS_FIELDS`].
    pub fn validate_geometry(&self) -> Result<(), InvalidValue> {
        let p = self;
        // Section 3: the rolling radius ρ_p = r_bp·tan α + p_b·(φ − ½) must stay positive
        // over the path of contact, i.e. z·tan α > π for both gears (r_b = m·z·cos α/2,
        // p_b = π·m·cos α); at or below it the Hertz radius and the flash temperature
        // are undefined.
        let t = p.alpha_deg.to_radians().tan();
        check("z_p", p.z_p as f64, p.z_p as f64 * t > std::f64::consts::PI,
            "too few teeth for alpha_deg: z_p·tan α must exceed π (else the rolling radius turns negative on the path of contact, section 3)")?;
        check("z_g", p.z_g as f64, p.z_g as f64 * t > std::f64::consts::PI,
            "too few teeth for alpha_deg: z_g·tan α must exceed π (else the rolling radius turns negative on the path of contact, section 3)")?;
        // Section 7, Eq. 5 divides by r_b² − r_0²: the shaft must lie inside both base circles.
        let rb = |z: u32| p.module * z as f64 * p.alpha_deg.to_radians().cos() / 2.0;
        check(
            "r_0",
            p.r_0,
            p.r_0 < rb(p.z_p).min(rb(p.z_g)),
            "must be smaller than both base radii m·z·cos α/2 (section 7, Eq. 5 divides by r_b² − r_0²)",
        )?;
        Ok(())
    }

    /// The fields that [`Params::validate_geometry`] and [`RunSettings::validate`] read
    /// together; every other check reads one field alone.
    pub const CROSS_FIELDS: &'static [&'static str] = &["z_p", "z_g", "alpha_deg", "module", "r_0", "gamma", "N_f"];
}

/// Default `motion_tol` (see docs/GUIDE.md, "Motion states").
pub const MOTION_TOL: f64 = 0.05;
/// Default `lyapunov_tol` (see docs/GUIDE.md, "Motion states").
pub const LYAPUNOV_TOL: f64 = 0.005;

/// Upper bound of the tooth counts.
pub const MAX_TEETH: u32 = 10_000;
/// Upper bound of `steps_per_period` (256 times the default; a period's stage grid and
/// time terms are allocated per job).
pub const MAX_STEPS_PER_PERIOD: u32 = 65_536;
/// Upper bound of `settle_extend`: 64 further records (a 200-period record: 12800
/// periods), past which an unsettled row is long transient chaos or a slow drift that
/// more of the same will not settle.
pub const MAX_SETTLE_EXTEND: u32 = 64;
/// Upper bound of every period or round count.
pub const MAX_PERIODS: u32 = 1_000_000_000;

impl RunSettings {
    /// Checks the settings on their own and against the parameters (`N_f` against the step).
    pub fn validate(&self, params: &Params) -> Result<(), InvalidValue> {
        let r = self;
        check("N_w", r.N_w as f64, r.N_w >= 1, "must be a whole number >= 1")?;
        check(
            "steps_per_period",
            r.steps_per_period as f64,
            r.steps_per_period >= 16 && r.steps_per_period % 2 == 0,
            "must be an even whole number >= 16",
        )?;
        check(
            "steps_per_period",
            r.steps_per_period as f64,
            r.steps_per_period <= MAX_STEPS_PER_PERIOD,
            "must be at most 65536",
        )?;
        check(
            "steps_per_period",
            r.steps_per_period as f64,
            r.steps_per_period as u64 % (2 * r.N_w as u64) == 0,
            "must be a multiple of 2·N_w (so the pitch point and the bin edges fall on step boundaries)",
        )?;
        for (name, v) in
            [("sample_period", r.sample_period), ("transient", r.transient), ("record", r.record), ("rounds", r.rounds)]
        {
            check(name, v as f64, v <= MAX_PERIODS, "must be at most 10^9")?;
        }
        check("sample_period", r.sample_period as f64, r.sample_period >= 1, "must be >= 1")?;
        check(
            "sample_average",
            r.sample_average as f64,
            r.sample_average >= 1 && r.sample_average <= r.sample_period,
            "must lie in [1, sample_period]",
        )?;
        check("cycles_per_round", r.cycles_per_round, r.cycles_per_round >= 0.0, "must be >= 0")?;
        check("max_period", r.max_period as f64, (1..=1024).contains(&r.max_period), "must lie in [1, 1024]")?;
        check("motion_tol", r.motion_tol, r.motion_tol >= 0.0, "must be >= 0")?;
        check("lyapunov_tol", r.lyapunov_tol, r.lyapunov_tol >= 0.0, "must be >= 0")?;
        check("floquet_periods", r.floquet_periods as f64, (1..=1 << 24).contains(&r.floquet_periods), "must lie in [1, 2^24]")?;
        check(
            "settle_extend",
            r.settle_extend as f64,
            r.settle_extend <= MAX_SETTLE_EXTEND,
            "must be a whole number in [0, 64]",
        )?;
        check("rounds", r.rounds as f64, r.rounds >= 1, "must be >= 1")?;
        check("discard_rounds", r.discard_rounds as f64, r.discard_rounds < r.rounds, "must be < rounds")?;
        // Section 4: the fastest fractal cosine makes γ^N_f cycles per period; give it >= 8 steps.
        let fastest = params.gamma.powf(params.N_f as f64);
        // written so that a NaN or infinite γ^N_f fails too
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let too_few = !(fastest * 8.0 <= r.steps_per_period as f64);
        if too_few {
            return Err(InvalidValue {
                name: "N_f",
                value: params.N_f as f64,
                allowed: "too high for steps_per_period: the fastest fractal cosine (γ^N_f cycles per period) needs at least 8 steps per cycle; lower N_f or raise steps_per_period",
            });
        }
        Ok(())
    }
}

/// The closest names to `name` among `candidates` (for "did you mean" messages).
pub fn close_matches<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let lname = name.to_lowercase();
    let mut scored: Vec<(f64, &str)> =
        candidates.into_iter().map(|c| (strsim::jaro_winkler(&lname, &c.to_lowercase()), c)).filter(|(s, _)| *s > 0.75).collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    scored.into_iter().take(3).map(|(_, c)| c).collect()
}

/// " (did you mean A, B?)" for the close matches of `name`, or "" when none is close: the
/// one suggestion helper of specs, `--set`, `plot` columns and selections.
pub fn did_you_mean<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    let mut close = close_matches(name, candidates);
    close.dedup();
    if close.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", close.join(", "))
    }
}

/// A `NAME=VALUE` override that cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OverrideError {
    #[error("--set {0:?}: expected NAME=VALUE, e.g. --set Omega=2.5")]
    Syntax(String),
    #[error("--set {name}={value}: {value:?} is not a number")]
    NotNumber { name: String, value: String },
    #[error("--set {name}: unknown name{hint}; allowed: any parameter or run setting of MODEL.md section 12 (`gearsweep single --list` shows them)")]
    Unknown { name: String, hint: String },
    #[error("--set {0}")]
    Value(String),
}

/// Applies one `NAME=VALUE` override to the parameters or the run settings.
pub fn apply_override(params: &mut Params, run: &mut RunSettings, spec: &str) -> Result<(), OverrideError> {
    let (name, value) = spec.split_once('=').ok_or_else(|| OverrideError::Syntax(spec.into()))?;
    let (name, value) = (name.trim(), value.trim());
    let v: f64 = value.parse().map_err(|_| OverrideError::NotNumber { name: name.into(), value: value.into() })?;
    let r = if Params::NAMES.contains(&name) {
        params.set(name, v)
    } else if RunSettings::NAMES.contains(&name) {
        run.set(name, v)
    } else {
        let hint = did_you_mean(name, Params::NAMES.iter().chain(RunSettings::NAMES).copied());
        return Err(OverrideError::Unknown { name: name.into(), hint });
    };
    r.map_err(|e| OverrideError::Value(e.to_string()))
}
