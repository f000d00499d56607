//! Every file of ../shared/golden/ against the engine, within each file's tolerances.

use crate::common::*;
use gearsweep::integrate::{GearSystem, Rk4};
use gearsweep::job::Status;
use gearsweep::model::backlash::{Fractal, FractalInputs};
use gearsweep::model::bearing::capone;
use gearsweep::model::rhs::{rhs, RhsAt};
use gearsweep::model::tables::PhaseTable;
use gearsweep::model::thermal::ThermalTables;
use gearsweep::model::wear::wear_table;
use gearsweep::model::{Derived, Model, RunSettings};
use gearsweep::observe::bins::ForceBins;
use gearsweep::observe::eccentricity::MaxEccentricity;

#[test]
fn golden_derived() {
    let g = load("derived.json");
    let tol = Tol::of(&g);
    let p = params(Some(&g["physical"]), None, &[]);
    let d = Derived::new(&p);
    let mut c = Checker::default();
    let e = &g["expect"];
    let got = [
        ("m_p", d.m_p),
        ("m_g", d.m_g),
        ("I_p", d.I_p),
        ("I_g", d.I_g),
        ("m_e", d.m_e),
        ("omega_n", d.omega_n),
        ("sigma_b_bar", d.sigma_b_bar),
        ("m1_bar", d.m1_bar),
        ("m2_bar", d.m2_bar),
        ("mp_bar", d.mp_bar),
        ("mg_bar", d.mg_bar),
        ("r_bp", d.r_bp),
        ("r_bg", d.r_bg),
        ("p_b", d.p_b),
        ("clearance_ratio", d.clearance_ratio),
    ];
    assert_eq!(got.len(), e.as_object().unwrap().len(), "every expected value is checked");
    for (k, v) in got {
        c.num(tol, k, v, e[k].as_f64().unwrap_or_else(|| panic!("derived.json lacks {k}")));
    }
    c.finish("derived.json");
}

#[test]
fn golden_capone() {
    let g = load("capone.json");
    let tol = Tol::of(&g);
    let mut c = Checker::default();
    for (i, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let f = |k: &str| case[k].as_f64().unwrap();
        let (fx, fy) = capone(f("x"), f("y"), f("xdot"), f("ydot"));
        c.vec(tol, &format!("case {i} f"), &[fx, fy], &case["f"]);
    }
    c.finish("capone.json");
}

#[test]
fn golden_fractal() {
    let g = load("fractal.json");
    let tol = Tol::of(&g);
    let mut c = Checker::default();
    for (i, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let f = |k: &str| case[k].as_f64().unwrap();
        let fr = Fractal::new(&FractalInputs {
            omega: f("Omega"),
            d: f("D"),
            g: f("G"),
            gamma: f("gamma"),
            n_f: case["N_f"].as_u64().unwrap() as u32,
        });
        c.num(tol, &format!("case {i} z"), fr.z(f("tau")), f("z"));
    }
    c.finish("fractal.json");
}

#[test]
fn golden_rhs() {
    let g = load("rhs.json");
    let tol = Tol::of(&g);
    let mut c = Checker::default();
    for (i, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let p = params(Some(&g["physical"]), Some(&case["knobs"]), &[]);
        let m = Model::new(&p);
        let wear = PhaseTable::new(vecf(&case["wear_table"]));
        let comp = PhaseTable::new(vecf(&case["compliance_table"]));
        let s = arr18(&case["state"]);
        let f = |k: &str| case[k].as_f64().unwrap();
        let at = RhsAt { tau: f("tau"), phi: f("phi"), lambda: f("lambda"), wear: &wear, compliance: &comp };
        let (ds, e) = rhs(&m, &at, &s);
        c.vec(tol, &format!("case {i} derivative"), &ds, &case["derivative"]);
        c.num(tol, &format!("case {i} mesh_force"), e.mesh_force, f("mesh_force"));
        c.num(tol, &format!("case {i} contact_force"), e.contact_force, f("contact_force"));
    }
    c.finish("rhs.json");
}

#[test]
fn golden_tables() {
    let g = load("tables.json");
    let tol = Tol::of(&g);
    let mut c = Checker::default();
    for (i, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let extra = [("Omega", &case["Omega"]), ("mu_m", &case["mu_m"]), ("F_m", &case["F_m"])];
        let p = params(Some(&g["physical"]), None, &extra);
        let d = Derived::new(&p);
        let bins = vecf(&case["contact_force_bins"]);
        let th = ThermalTables::from_bins(&p, &d, &bins);
        let w = wear_table(&p, &d, &bins, 1.0);
        c.vec(tol, &format!("case {i} flash"), &th.flash_k.values, &case["flash_temperature_K"]);
        c.vec(tol, &format!("case {i} compliance"), &th.compliance.values, &case["thermal_compliance"]);
        c.vec(tol, &format!("case {i} wear"), &w.values, &case["wear_per_cycle"]);
    }
    c.finish("tables.json");
}

/// System I for `periods` periods through the stepper, then one System III-style round
/// with H̄ = ΔH̄·N_initial and the thermal table of the last period's bins.
#[test]
fn golden_trajectory() {
    let g = load("trajectory.json");
    let tol = Tol::of(&g);
    let mut c = Checker::default();
    for (i, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let p = params(Some(&g["physical"]), Some(&case["knobs"]), &[]);
        let m = Model::new(&p);
        let run = RunSettings {
            steps_per_period: case["steps_per_period"].as_u64().unwrap() as u32,
            N_w: case["bins"].as_u64().unwrap() as u32,
            ..RunSettings::default()
        };
        let periods = case["periods"].as_u64().unwrap();
        let mut st = Rk4::new(GearSystem::new(&m, &run).unwrap());
        let mut ecc = MaxEccentricity::new(&m);
        let mut s = arr18(&case["initial_state"]);
        assert_eq!(s, m.initial_state(), "case {i}: initial state of section 6");
        let mut bins = ForceBins::new(st.system().bins(), st.steps_per_period());
        for n in 0..periods {
            if n + 1 == periods {
                st.period(n, &mut s, &mut [], &mut (&mut ecc, &mut bins)).unwrap();
            } else {
                st.period(n, &mut s, &mut [], &mut ecc).unwrap();
            }
        }
        let si = &case["system_i"];
        assert_eq!(si["status"].as_str(), Some(Status::Ok.as_str()));
        let table = bins.table();
        let stats = bins.stats().unwrap();
        c.vec(tol, &format!("case {i} system_i final_state"), &s, &si["final_state"]);
        c.vec(tol, &format!("case {i} system_i bins"), &table.values, &si["contact_force_bins"]);
        c.num(tol, &format!("case {i} mean_force"), stats.mean, si["mean_force"].as_f64().unwrap());
        c.num(tol, &format!("case {i} max_force"), stats.max, si["max_force"].as_f64().unwrap());
        c.num(tol, &format!("case {i} min_force"), stats.min, si["min_force"].as_f64().unwrap());
        c.num(tol, &format!("case {i} max_ecc"), ecc.max(), si["max_eccentricity"].as_f64().unwrap());

        let rd = &case["round"];
        let wear = wear_table(&m.p, &m.d, &table.values, m.p.N_initial);
        let th = ThermalTables::from_bins(&m.p, &m.d, &table.values);
        c.vec(tol, &format!("case {i} round wear"), &wear.values, &rd["wear_table"]);
        c.vec(tol, &format!("case {i} round compliance"), &th.compliance.values, &rd["compliance_table"]);
        st.system_mut().set_tables(&wear, &th.compliance);
        let mut rb = ForceBins::new(st.system().bins(), st.steps_per_period());
        st.period(periods, &mut s, &mut [], &mut rb).unwrap();
        c.vec(tol, &format!("case {i} round final_state"), &s, &rd["final_state"]);
        c.vec(tol, &format!("case {i} round bins"), &rb.table().values, &rd["contact_force_bins"]);
    }
    c.finish("trajectory.json");
}
