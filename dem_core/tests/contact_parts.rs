//! Single-contact tests of the contact-law parts (hysteretic normal, linear cohesion, JKR) and
//! of the parallel bond, driven directly through `ContactLaw::evaluate` and
//! `ParallelBond::update` with hand-built kinematics (reference dem-models.md §4–7, §9, §10).

use dem_core::bond::{BondKinematics, BondState, ParallelBond};
use dem_core::contact::cohesion::intersection_area;
use dem_core::contact::{
    CohesionArea, CohesionModel, ContactHistory, ContactKinematics, ContactLaw, HertzNormal,
    HystereticNormal, JkrCohesion, JkrFrictionLoad, LinearCohesion, MindlinTangential, NormalModel,
    RollingModel, TangentialForm, TangentialModel,
};
use dem_core::material::{Material, PairCoefficients, PairParams};
use dem_core::Vec3;
use std::f64::consts::PI;

const R_EFF: f64 = 2.5e-3;
const M_EFF: f64 = 6.8e-4;

/// Clay-like soil pair: G = 2e7 Pa, ν = 0.3, yield strength 2.21 MPa (spec/harvester.md).
fn clay(restitution: f64) -> PairParams {
    let mut m = Material::new("clay", 2600.0, 2.0 * 2e7 * 1.3, 0.3);
    m.yield_strength = 2.21e6;
    PairParams::mix(
        &m,
        &m,
        PairCoefficients {
            restitution,
            friction: 0.388,
            rolling_friction: 0.192,
            cohesion_scale: 1.0,
        },
    )
}

/// Sandy-loam soil pair: G = 1.7e7 Pa, ν = 0.3.
fn loam() -> PairParams {
    let m = Material::new("loam", 2600.0, 2.0 * 1.7e7 * 1.3, 0.3);
    PairParams::mix(
        &m,
        &m,
        PairCoefficients {
            restitution: 0.6,
            friction: 0.45,
            rolling_friction: 0.18,
            cohesion_scale: 1.0,
        },
    )
}

fn kin(overlap: f64, vn: f64) -> ContactKinematics {
    ContactKinematics {
        normal: Vec3::z(),
        overlap,
        r_eff: R_EFF,
        m_eff: M_EFF,
        vn,
        vt: Vec3::zeros(),
        omega_rel: Vec3::zeros(),
    }
}

fn law(normal: NormalModel, tangential: TangentialModel, cohesion: CohesionModel) -> ContactLaw {
    ContactLaw {
        normal,
        tangential,
        rolling: RollingModel::None,
        cohesion,
    }
}

fn hscm(stiffness_factor: Option<f64>, damping_factor: f64) -> NormalModel {
    NormalModel::Hysteretic(HystereticNormal {
        stiffness_factor,
        damping_factor,
    })
}

fn hertz() -> NormalModel {
    NormalModel::Hertz(HertzNormal { clipped: false })
}

fn jkr(gamma: f64) -> JkrCohesion {
    JkrCohesion {
        surface_energy: gamma,
        friction_load: JkrFrictionLoad::Repulsive,
    }
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

// ---------------------------------------------------------------- hysteretic spring (§4)

#[test]
fn hscm_loop_loads_on_k1_unloads_on_k2_and_reloads_onto_k1() {
    let e = 0.467;
    let p = clay(e);
    let lw = law(hscm(None, 0.0), TangentialModel::None, CohesionModel::None);
    let k1 = 5.0 * R_EFF * 2.21e6;
    let k2 = k1 / (e * e);
    let mut h = ContactHistory::default();
    let f = |d: f64, h: &mut ContactHistory| lw.evaluate(&kin(d, 0.0), &p, h, 1e-6).normal;

    let dmax = 2e-5;
    for s in 1..=100 {
        let d = dmax * s as f64 / 100.0;
        assert!(close(f(d, &mut h), k1 * d, 1e-12), "loading on K1 at {d}");
    }
    let d0 = dmax * (1.0 - e * e);
    assert!(close(h.normal[0], dmax, 1e-15) && close(h.normal[1], d0, 1e-12));
    // Unloading on K2 from the residual overlap δ0 = δ_max (1 − e²).
    for s in (0..100).rev() {
        let d = d0 + (dmax - d0) * s as f64 / 100.0;
        let want = k2 * (d - d0);
        assert!(
            (f(d, &mut h) - want).abs() <= 1e-9 * k1 * dmax,
            "unloading at {d}"
        );
    }
    // Zero force once δ ≤ δ0, while the overlap is still positive.
    for d in [d0, 0.9 * d0, 0.3 * d0, 1e-9] {
        assert_eq!(f(d, &mut h), 0.0, "no force at δ = {d} ≤ δ0");
    }
    assert!(close(h.normal[1], d0, 1e-12), "δ0 kept while in contact");
    // Reload: on K2 up to δ_max, where it meets the K1 line, then along K1 with new history.
    let mut last = 0.0;
    for s in 1..=200 {
        let d = d0 + (1.5 * dmax - d0) * s as f64 / 200.0;
        let fr = f(d, &mut h);
        let want = if d <= dmax { k2 * (d - d0) } else { k1 * d };
        assert!((fr - want).abs() <= 1e-9 * k1 * dmax, "reload at {d}");
        assert!(fr <= k1 * d * (1.0 + 1e-12), "never above the K1 line");
        assert!(fr > last, "monotonic reload");
        last = fr;
    }
    assert!(close(h.normal[0], 1.5 * dmax, 1e-12));
    // After separation the engine resets the history: a new contact starts on K1.
    let mut fresh = ContactHistory::default();
    assert!(close(f(1e-5, &mut fresh), k1 * 1e-5, 1e-12));
}

/// Integrates m* δ̈ = −F(δ) through one impact and returns (rebound/impact speed, work
/// returned/work done by the spring).
fn hscm_bounce(lw: &ContactLaw, p: &PairParams, v0: f64) -> (f64, f64) {
    let k1 = 5.0 * R_EFF * p.yield_strength;
    let dt = PI * (M_EFF / (k1 / (p.restitution * p.restitution))).sqrt() / 4000.0;
    let mut h = ContactHistory::default();
    let (mut d, mut v) = (0.0f64, v0); // overlap and its rate (approach positive)
    let mut f = 0.0;
    let (mut w_in, mut w_out) = (0.0, 0.0);
    for _ in 0..10_000_000 {
        // Velocity Verlet on the overlap; the law sees vn = −δ̇.
        let vh = v - 0.5 * dt * f / M_EFF;
        let dn = d + vh * dt;
        let fn_ = if dn > 0.0 {
            lw.evaluate(&kin(dn, -vh), p, &mut h, dt).normal
        } else {
            0.0
        };
        let work = 0.5 * (f + fn_) * (dn - d);
        if dn > d {
            w_in += work;
        } else {
            w_out -= work;
        }
        d = dn;
        f = fn_;
        v = vh - 0.5 * dt * f / M_EFF;
        if d <= 0.0 && v < 0.0 {
            return (-v / v0, w_out / w_in);
        }
    }
    panic!("contact did not end");
}

#[test]
fn hscm_quasi_static_loop_returns_e_squared_of_the_energy() {
    for e in [0.467, 0.05, 0.8] {
        let p = clay(e);
        let lw = law(hscm(None, 0.0), TangentialModel::None, CohesionModel::None);
        let (e_out, energy_ratio) = hscm_bounce(&lw, &p, 0.5);
        assert!(
            close(energy_ratio, e * e, 2e-3),
            "e = {e}: returned/stored work {energy_ratio} vs e² = {}",
            e * e
        );
        assert!(
            close(e_out, e, 2e-3),
            "e = {e}: rebound restitution {e_out}"
        );
    }
}

#[test]
fn hscm_damping_factor_is_a_clipped_dashpot_on_the_branch_stiffness() {
    let e = 0.467;
    let p = clay(e);
    let zeta = 0.5;
    let lw = law(hscm(None, zeta), TangentialModel::None, CohesionModel::None);
    let k1 = 5.0 * R_EFF * 2.21e6;
    let k2 = k1 / (e * e);
    let mut h = ContactHistory::default();
    let v = 0.1;
    let fl = lw.evaluate(&kin(1e-5, -v), &p, &mut h, 1e-6).normal;
    assert!(close(
        fl,
        k1 * 1e-5 + 2.0 * zeta * (M_EFF * k1).sqrt() * v,
        1e-12
    ));
    let d0 = 1e-5 * (1.0 - e * e);
    let d = 0.5 * (1e-5 + d0);
    let fu = lw.evaluate(&kin(d, 1e-3), &p, &mut h, 1e-6).normal;
    let want = k2 * (d - d0) - 2.0 * zeta * (M_EFF * k2).sqrt() * 1e-3;
    assert!(
        close(fu, want, 1e-12),
        "unloading dashpot on K2: {fu} vs {want}"
    );
    let fc = lw.evaluate(&kin(d, 10.0), &p, &mut h, 1e-6).normal;
    assert_eq!(fc, 0.0, "the dashpot never pulls");
    // With damping the rebound is slower than e.
    let (e_out, _) = hscm_bounce(&lw, &p, 0.5);
    assert!(e_out < 0.95 * e, "damped rebound {e_out}");
}

#[test]
fn hscm_stiffness_factor_sets_the_tangential_spring() {
    let e = 0.467;
    let p = clay(e);
    let k1 = 5.0 * R_EFF * 2.21e6;
    let mindlin = TangentialModel::Mindlin(MindlinTangential {
        form: TangentialForm::Incremental,
    });
    let (dt, vt, d) = (1e-6, 1e-3, 2e-5);
    let tangential = |sf: Option<f64>| {
        let lw = law(hscm(sf, 0.0), mindlin, CohesionModel::None);
        let mut h = ContactHistory::default();
        let mut k = kin(d, 0.0);
        k.vt = Vec3::x() * vt;
        lw.evaluate(&k, &p, &mut h, dt).tangential.x
    };
    let expect = |st: f64| {
        let gamma = -2.0 * (5.0f64 / 6.0).sqrt() * p.beta * (st * M_EFF).sqrt();
        -st * vt * dt - gamma * vt
    };
    let with = tangential(Some(0.85));
    assert!(
        close(with, expect(0.85 * k1), 1e-12),
        "{with} vs k_t = 0.85 K1"
    );
    let without = tangential(None);
    let st_mindlin = 8.0 * p.shear_eff * (R_EFF * d).sqrt();
    assert!(
        close(without, expect(st_mindlin), 1e-12),
        "Mindlin fallback"
    );
    assert!(!close(with, without, 1e-3));
}

#[test]
fn hscm_energy_stiffness_and_time_step_functions() {
    let e = 0.467;
    let p = clay(e);
    let n = hscm(None, 0.0);
    let lw = law(n, TangentialModel::None, CohesionModel::None);
    let k1 = 5.0 * R_EFF * 2.21e6;
    let k2 = k1 / (e * e);
    assert!(close(
        n.elastic_energy(1e-5, R_EFF, &p),
        0.5 * e * e * k1 * 1e-10,
        1e-12
    ));
    assert!(close(n.stiffness_at(1e-5, R_EFF, &p), k2, 1e-12));
    let dt = lw.critical_time_step(&p, R_EFF, M_EFF);
    assert!(close(dt, 0.2 * 2.0 * PI * (M_EFF / k2).sqrt(), 1e-12));
    assert_eq!(
        law(hertz(), TangentialModel::None, CohesionModel::None)
            .critical_time_step(&p, R_EFF, M_EFF),
        f64::INFINITY
    );
    // On the unloading branch dU/dδ = F.
    let mut h = ContactHistory::default();
    lw.evaluate(&kin(2e-5, 0.0), &p, &mut h, 1e-6);
    let d = 1.8e-5;
    let eps = 1e-9;
    let du = (lw.potential_energy(d + eps, R_EFF, &p, &h)
        - lw.potential_energy(d - eps, R_EFF, &p, &h))
        / (2.0 * eps);
    let f = lw.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal;
    assert!(close(du, f, 1e-6), "dU/dδ {du} vs F {f}");
    // A pair without yield strength is rejected.
    let m = Material::new("no-yield", 2600.0, 5e7, 0.3);
    let bare = PairParams::mix(&m, &m, PairCoefficients::default());
    assert!(lw.validate_pair(&bare).is_err());
    assert!(lw.validate_pair(&p).is_ok() && lw.validate().is_ok());
    assert!(law(
        hscm(Some(-1.0), 0.0),
        TangentialModel::None,
        CohesionModel::None
    )
    .validate()
    .is_err());
}

// ---------------------------------------------------------------- linear cohesion (§5)

#[test]
fn linear_cohesion_adds_minus_k_times_area_while_overlapping() {
    let p = clay(0.467);
    let k = 20_965.7;
    let hertz_only = law(hertz(), TangentialModel::None, CohesionModel::None);
    for (area, c) in [(CohesionArea::V2, 2.0 * PI), (CohesionArea::V1, 8.0 * PI)] {
        let lw = law(
            hertz(),
            TangentialModel::None,
            CohesionModel::Linear(LinearCohesion {
                energy_density: k,
                area,
            }),
        );
        for d in [1e-7, 3e-6, 2e-5, 1e-4] {
            let mut h = ContactHistory::default();
            let f = lw.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal;
            let fh = hertz_only.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal;
            assert!(
                close(fh - f, k * c * R_EFF * d, 1e-9),
                "{area:?} at δ = {d}"
            );
        }
        assert!(!lw.acts_at_gap() && lw.max_gap(&p, R_EFF) == 0.0);
        assert!(!lw.is_active(-1e-9, &ContactHistory::default(), &p, R_EFF));
        assert!(!lw.is_active(
            0.0,
            &ContactHistory {
                steps: 5,
                ..Default::default()
            },
            &p,
            R_EFF
        ));
    }
    // V2's area is the sphere–sphere intersection circle to first order in δ/R.
    let (r, d) = (5e-3, 5e-5);
    let exact = intersection_area(r, r, d);
    let v2 = CohesionArea::V2.area(d, r / 2.0);
    assert!(
        close(v2, exact, 2.0 * d / (8.0 * r / 2.0)),
        "pair: {v2} vs {exact}"
    );
    let plane = intersection_area(r, f64::INFINITY, d);
    assert!(close(
        CohesionArea::V2.area(d, r),
        plane,
        2.0 * d / (2.0 * r)
    ));
    // V2 = ¼ V1 for a monodisperse pair (reference §5).
    assert!(close(
        CohesionArea::V2.area(d, r / 2.0),
        0.25 * CohesionArea::V1.area(d, r / 2.0),
        1e-15
    ));
}

#[test]
fn linear_cohesion_keeps_the_repulsive_load_for_friction_and_composes_with_hscm() {
    let p = clay(0.467);
    let k = 20_965.7;
    let coh = CohesionModel::Linear(LinearCohesion {
        energy_density: k,
        area: CohesionArea::V2,
    });
    let mindlin = TangentialModel::Mindlin(MindlinTangential {
        form: TangentialForm::Incremental,
    });
    let lw = law(hscm(Some(0.85), 0.0), mindlin, coh);
    let k1 = 5.0 * R_EFF * 2.21e6;
    let d = 1e-5;
    let mut h = ContactHistory::default();
    let mut kk = kin(d, 0.0);
    kk.vt = Vec3::x() * 1e3; // far beyond the Coulomb limit: sliding
    let cf = lw.evaluate(&kk, &p, &mut h, 1e-6);
    assert!(close(cf.normal, k1 * d - k * 2.0 * PI * R_EFF * d, 1e-12));
    assert!(
        close(cf.tangential.norm(), 0.388 * k1 * d, 1e-12),
        "friction limit μ × repulsive K1 δ, not the net force"
    );
    // Potential: recoverable spring energy + cohesion; on the unloading branch its
    // derivative is the net elastic force.
    let e2 = 0.467f64 * 0.467;
    let du_at = |d: f64, h: &ContactHistory| {
        let eps = 1e-10;
        (lw.potential_energy(d + eps, R_EFF, &p, h) - lw.potential_energy(d - eps, R_EFF, &p, h))
            / (2.0 * eps)
    };
    let coh_force = |d: f64| k * 2.0 * PI * R_EFF * d;
    let du = du_at(d, &ContactHistory::default());
    assert!(
        close(du, e2 * k1 * d - coh_force(d), 1e-5),
        "virgin: dU/dδ = {du}"
    );
    let mut h = ContactHistory::default();
    lw.evaluate(&kin(2e-5, 0.0), &p, &mut h, 1e-6);
    let d = 1.5e-5;
    let f = lw.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal;
    let du = du_at(d, &h);
    assert!(close(du, f, 1e-5), "unloading: dU/dδ = {du} vs F = {f}");
}

// ---------------------------------------------------------------- JKR (§6)

fn jkr_law(gamma: f64) -> ContactLaw {
    law(
        hertz(),
        TangentialModel::None,
        CohesionModel::Jkr(jkr(gamma)),
    )
}

#[test]
fn jkr_identities_of_the_reference() {
    let p = loam();
    let g = 10.0;
    let j = jkr(g);
    let e = p.youngs_eff;
    let fscale = PI * g * R_EFF;
    // Cut-off radius: F(a_c) = −1.5 π γ R* (the documented pull-out force).
    let ac = j.cutoff_radius(R_EFF, &p);
    let want_ac = (9.0 * PI * g * R_EFF * R_EFF / (2.0 * e) * (0.75 - 0.5f64.sqrt())).cbrt();
    assert!(close(ac, want_ac, 1e-14));
    assert!(close(
        j.force_at_radius(ac, R_EFF, &p),
        -1.5 * fscale,
        1e-12
    ));
    assert!(close(j.pull_out_force(R_EFF, &p), -1.5 * fscale, 1e-15));
    assert!(close(
        j.cutoff_overlap(R_EFF, &p),
        j.overlap_at_radius(ac, R_EFF, &p),
        1e-14
    ));
    // δ = 0: a³ = 4πγR*²/E*, F = −(8/3) π γ R*.
    let a0 = j.contact_radius(0.0, R_EFF, &p);
    assert!(close(a0.powi(3), 4.0 * PI * g * R_EFF * R_EFF / e, 1e-12));
    let lw = jkr_law(g);
    let mut h = ContactHistory {
        steps: 1,
        ..Default::default()
    };
    let f0 = lw.evaluate(&kin(0.0, 0.0), &p, &mut h, 1e-6).normal;
    assert!(
        close(f0, -8.0 / 3.0 * fscale, 1e-12),
        "F(δ=0) = {}",
        f0 / fscale
    );
    // Minimum over the stable branch: −3 π γ R* at a³ = 9πγR*²/(4E*).
    let dc = j.cutoff_overlap(R_EFF, &p);
    let (mut fmin, mut amin) = (f64::INFINITY, 0.0);
    for s in 0..=40_000 {
        let d = dc + (0.5 * dc.abs()) * s as f64 / 40_000.0 * 3.0;
        let f = lw.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal;
        if f < fmin {
            fmin = f;
            amin = h.normal[0];
        }
    }
    assert!(
        close(fmin, -3.0 * fscale, 1e-7),
        "min F = {} π γ R*",
        fmin / fscale
    );
    assert!(close(
        amin.powi(3),
        9.0 * PI * g * R_EFF * R_EFF / (4.0 * e),
        1e-3
    ));
    // The solver inverts δ(a) on the stable branch everywhere in the active range.
    for s in 0..=1000 {
        let d = dc + (50.0 * dc.abs()) * s as f64 / 1000.0;
        let a = j.contact_radius(d, R_EFF, &p);
        assert!((j.overlap_at_radius(a, R_EFF, &p) - d).abs() <= 1e-12 * dc.abs().max(d.abs()));
        assert!(a >= 0.5f64.powf(2.0 / 3.0) * (PI * g * R_EFF * R_EFF / e).cbrt() * (1.0 - 1e-12));
    }
    // At the cut-off the stable-branch force is ≈ −1.83 π γ R* (a_c lies on the unstable
    // branch, see contact::jkr).
    let fc = lw
        .evaluate(&kin(dc * (1.0 - 1e-9), 0.0), &p, &mut h, 1e-6)
        .normal
        / fscale;
    assert!(fc < -1.8 && fc > -1.9, "force at the cut-off {fc} π γ R*");
}

#[test]
fn jkr_without_surface_energy_is_hertz_mindlin() {
    let p = loam();
    let mindlin = TangentialModel::Mindlin(MindlinTangential {
        form: TangentialForm::Total,
    });
    let hm = law(hertz(), mindlin, CohesionModel::None);
    let j0 = law(hertz(), mindlin, CohesionModel::Jkr(jkr(0.0)));
    let jsmall = law(hertz(), mindlin, CohesionModel::Jkr(jkr(1e-9)));
    let (mut h1, mut h2, mut h3) = Default::default();
    for s in 1..200 {
        let d = 1e-6 * s as f64;
        let mut k = kin(d, -0.05);
        k.vt = Vec3::new(0.01, 0.02, 0.0);
        let a = hm.evaluate(&k, &p, &mut h1, 1e-6);
        let b = j0.evaluate(&k, &p, &mut h2, 1e-6);
        let c = jsmall.evaluate(&k, &p, &mut h3, 1e-6);
        assert!(
            close(a.normal, b.normal, 1e-12)
                && (a.tangential - b.tangential).norm() <= 1e-12 * a.tangential.norm()
        );
        assert!(close(a.normal, c.normal, 1e-3), "γ → 0 approaches Hertz");
    }
    assert!(!j0.is_active(-1e-12, &h2, &p, R_EFF) && j0.max_gap(&p, R_EFF) == 0.0);
}

#[test]
fn jkr_same_curve_loading_and_unloading() {
    let p = loam();
    let lw = jkr_law(10.0);
    let dc = lw.max_gap(&p, R_EFF);
    let mut h = ContactHistory::default();
    let path: Vec<f64> = (0..=400)
        .map(|s| -0.99 * dc + 3.0 * dc * s as f64 / 400.0)
        .collect();
    // Touch first, then load up and unload down the same overlaps.
    lw.evaluate(&kin(1e-7, 0.0), &p, &mut h, 1e-6);
    let up: Vec<f64> = path
        .iter()
        .map(|&d| lw.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal)
        .collect();
    let down: Vec<f64> = path
        .iter()
        .rev()
        .map(|&d| lw.evaluate(&kin(d, 0.0), &p, &mut h, 1e-6).normal)
        .collect();
    for (u, d) in up.iter().zip(down.iter().rev()) {
        assert!((u - d).abs() <= 1e-12 * (PI * 10.0 * R_EFF), "{u} vs {d}");
    }
}

#[test]
fn jkr_acts_across_a_gap_after_contact_until_the_cut_off() {
    let p = loam();
    let g = 10.0;
    let lw = jkr_law(g);
    let j = jkr(g);
    assert!(lw.acts_at_gap());
    let dc = j.cutoff_overlap(R_EFF, &p);
    assert!(dc < 0.0);
    assert!(close(lw.max_gap(&p, R_EFF), -dc, 1e-15));
    assert!(
        lw.max_gap(&p, 2.0 * R_EFF) > lw.max_gap(&p, R_EFF),
        "gap grows with R*"
    );
    let fresh = ContactHistory::default();
    assert!(
        !lw.is_active(0.1 * dc, &fresh, &p, R_EFF),
        "no force before first touch"
    );
    assert!(lw.is_active(1e-9, &fresh, &p, R_EFF));
    let mut h = ContactHistory::default();
    let touch = lw.evaluate(&kin(1e-9, -0.01), &p, &mut h, 1e-6);
    assert!(touch.normal < 0.0, "attractive on first touch");
    assert!(h.steps > 0);
    for frac in [0.1, 0.5, 0.9, 0.999] {
        assert!(
            lw.is_active(frac * dc, &h, &p, R_EFF),
            "active at {frac} δ_c"
        );
        let mut hh = h;
        let f = lw.evaluate(&kin(frac * dc, 0.0), &p, &mut hh, 1e-6).normal;
        assert!(f < -1.5 * PI * g * R_EFF, "attractive across the gap: {f}");
    }
    assert!(
        !lw.is_active(1.001 * dc, &h, &p, R_EFF),
        "inactive past the cut-off"
    );
    // Walls: r_eff = particle radius.
    assert!(lw.max_gap(&p, 5e-3) > 0.0);
}

#[test]
fn jkr_friction_load_rules() {
    let p = loam();
    let g = 10.0;
    let mindlin = TangentialModel::Mindlin(MindlinTangential {
        form: TangentialForm::Incremental,
    });
    for rule in [JkrFrictionLoad::Repulsive, JkrFrictionLoad::PullOffOffset] {
        let j = JkrCohesion {
            surface_energy: g,
            friction_load: rule,
        };
        let lw = law(hertz(), mindlin, CohesionModel::Jkr(j));
        for d in [-1e-6, 0.0, 2e-6, 2e-5] {
            let mut h = ContactHistory {
                steps: 1,
                ..Default::default()
            };
            let mut k = kin(d, 0.0);
            k.vt = Vec3::y() * 1e3; // sliding
            let cf = lw.evaluate(&k, &p, &mut h, 1e-6);
            let a = h.normal[0];
            let load = match rule {
                JkrFrictionLoad::Repulsive => 4.0 * p.youngs_eff * a.powi(3) / (3.0 * R_EFF),
                JkrFrictionLoad::PullOffOffset => cf.normal + 3.0 * PI * g * R_EFF,
            };
            assert!(load >= 0.0);
            assert!(
                close(cf.tangential.norm(), 0.45 * load, 1e-9),
                "{rule:?} at δ = {d}"
            );
        }
    }
}

#[test]
fn jkr_energy_derivative_is_the_force_and_law_validation() {
    let p = loam();
    let lw = jkr_law(10.0);
    let h = ContactHistory {
        steps: 3,
        ..Default::default()
    };
    let dc = lw.max_gap(&p, R_EFF);
    for frac in [-0.8, -0.3, 0.0, 0.5, 2.0, 10.0] {
        let d = frac * dc;
        let eps = 1e-6 * dc;
        let du = (lw.potential_energy(d + eps, R_EFF, &p, &h)
            - lw.potential_energy(d - eps, R_EFF, &p, &h))
            / (2.0 * eps);
        let mut hh = h;
        let f = lw.evaluate(&kin(d, 0.0), &p, &mut hh, 1e-6).normal;
        assert!(
            (du - f).abs() <= 1e-6 * (PI * 10.0 * R_EFF).max(f.abs()),
            "δ = {d}: {du} vs {f}"
        );
    }
    assert!(lw.validate().is_ok());
    let bad = law(
        hscm(None, 0.0),
        TangentialModel::None,
        CohesionModel::Jkr(jkr(10.0)),
    );
    assert!(bad.validate().is_err(), "JKR needs the Hertz normal part");
    assert!(jkr_law(-1.0).validate().is_err());
}

// ---------------------------------------------------------------- scene files

#[test]
fn contact_tables_parse_old_and_new_forms() {
    let old: ContactLaw = toml::from_str(
        "normal = { model = \"hertz\", clipped = false }\n\
         tangential = { model = \"mindlin\", form = \"total\" }\n\
         rolling = { model = \"elastic-plastic\" }\n",
    )
    .unwrap();
    assert_eq!(old.cohesion, CohesionModel::None);
    let clay: ContactLaw = toml::from_str(
        "normal = { model = \"hysteretic\", stiffness_factor = 0.85, damping_factor = 0.5 }\n\
         cohesion = { model = \"linear\", energy_density = 20965.7, area = \"v1\" }\n",
    )
    .unwrap();
    assert_eq!(
        clay.normal,
        hscm(Some(0.85), 0.5),
        "hysteretic parameters read"
    );
    assert_eq!(
        clay.cohesion,
        CohesionModel::Linear(LinearCohesion {
            energy_density: 20965.7,
            area: CohesionArea::V1
        })
    );
    let loam: ContactLaw = toml::from_str(
        "normal = { model = \"hertz\" }\n\
         cohesion = { model = \"jkr\", surface_energy = 10.0 }\n",
    )
    .unwrap();
    assert_eq!(loam.cohesion, CohesionModel::Jkr(jkr(10.0)));
    assert!(toml::from_str::<ContactLaw>(
        "normal = { model = \"hertz\" }\ncohesion = { model = \"jkr\", surface_energy = 1.0, typo = 1 }\n"
    )
    .is_err());
}

// ---------------------------------------------------------------- coarse-graining (§9)

#[test]
fn coarse_graining_scales_every_force_by_k_squared() {
    let kf = 2.5;
    let p = loam();
    let pc = clay(0.467);
    // JKR: the pull-off and the whole curve scale as k² when lengths scale as k.
    let lw = jkr_law(10.0);
    let big = lw.coarse_grained(kf);
    let CohesionModel::Jkr(jb) = big.cohesion else {
        panic!("JKR kept")
    };
    assert!(close(jb.surface_energy, 10.0 * kf, 1e-15));
    let h = ContactHistory {
        steps: 1,
        ..Default::default()
    };
    for d in [-1e-6, 0.0, 1e-5] {
        let (mut h1, mut h2) = (h, h);
        let f1 = lw.evaluate(&kin(d, 0.0), &p, &mut h1, 1e-6).normal;
        let mut k2 = kin(d * kf, 0.0);
        k2.r_eff *= kf;
        let f2 = big.evaluate(&k2, &p, &mut h2, 1e-6).normal;
        assert!(close(f2, kf * kf * f1, 1e-9), "JKR at δ = {d}");
    }
    assert!(close(
        big.max_gap(&p, kf * R_EFF),
        kf * lw.max_gap(&p, R_EFF),
        1e-12
    ));
    // HSCM + linear cohesion: parameters unchanged, forces ∝ k².
    let clay_law = law(
        hscm(Some(0.85), 0.0),
        TangentialModel::None,
        CohesionModel::Linear(LinearCohesion {
            energy_density: 20965.7,
            area: CohesionArea::V2,
        }),
    );
    assert_eq!(clay_law.coarse_grained(kf), clay_law);
    let f1 = clay_law
        .evaluate(&kin(1e-5, 0.0), &pc, &mut ContactHistory::default(), 1e-6)
        .normal;
    let mut k2 = kin(kf * 1e-5, 0.0);
    k2.r_eff *= kf;
    let f2 = clay_law
        .evaluate(&k2, &pc, &mut ContactHistory::default(), 1e-6)
        .normal;
    assert!(close(f2, kf * kf * f1, 1e-12));
    // Bonds: S ∝ 1/k, strengths fixed; force at a scaled displacement ∝ k², breakage strain
    // (displacement/size) unchanged.
    let b = crop_bond();
    let bb = b.coarse_grained(kf);
    assert_eq!(bb.normal_strength, b.normal_strength);
    assert_eq!(bb.disk_scale, b.disk_scale);
    let f_small = pull(&b, 5e-3, 1e-4).0;
    let f_big = pull(&bb, kf * 5e-3, kf * 1e-4).0;
    assert!(close(f_big, kf * kf * f_small, 1e-9));
    let u_small = pull(&b, 5e-3, 2e-3).1;
    let u_big = pull(&bb, kf * 5e-3, kf * 2e-3).1;
    assert!(
        u_small < 2e-3 && close(u_big, kf * u_small, 1e-9),
        "{u_big} vs {}",
        kf * u_small
    );
}

// ---------------------------------------------------------------- parallel bond (§7)

/// The crop bond of spec/harvester.md.
fn crop_bond() -> ParallelBond {
    ParallelBond {
        normal_stiffness_per_area: 1e9,
        shear_stiffness_per_area: 2.5e7,
        normal_strength: 1.3e6,
        shear_strength: 1.15e6,
        disk_scale: 1.0,
    }
}

fn bond_kin(r: f64, d: f64) -> BondKinematics {
    BondKinematics {
        normal: Vec3::z(),
        distance: d,
        radius_i: r,
        radius_j: r,
        v_rel: Vec3::zeros(),
        omega_rel: Vec3::zeros(),
        spin: Vec3::zeros(),
    }
}

/// Pulls two spheres of radius r apart along n in 2000 increments up to `u_max`; returns
/// (largest tensile force seen, extension at breakage or u_max).
fn pull(b: &ParallelBond, r: f64, u_max: f64) -> (f64, f64) {
    let steps = 20_000;
    let dt = 1e-6;
    let v = u_max / (steps as f64 * dt);
    let mut s = BondState::default();
    let mut fmax: f64 = 0.0;
    for step in 1..=steps {
        let mut k = bond_kin(r, 2.0 * r + v * dt * step as f64);
        k.v_rel = Vec3::z() * v;
        let out = b.update(&mut s, &k, dt);
        if out.broke {
            return (fmax, v * dt * step as f64);
        }
        fmax = fmax.max(-out.force_i.z);
    }
    (fmax, u_max)
}

#[test]
fn bond_tension_breaks_at_the_normal_strength_and_is_elastic_before() {
    let b = crop_bond();
    let r: f64 = 5e-3;
    let a = PI * r * r;
    let (dt, v) = (1e-6, 1e-2);
    let mut s = BondState::default();
    let mut broke_at = None;
    for step in 1..=1_000_000 {
        let u = v * dt * step as f64;
        let mut k = bond_kin(r, 2.0 * r + u);
        k.v_rel = Vec3::z() * v;
        let out = b.update(&mut s, &k, dt);
        if out.broke {
            broke_at = Some(u);
            break;
        }
        assert!(
            close(-out.force_i.z, b.normal_stiffness_per_area * a * u, 1e-9),
            "F = S_n A Δu"
        );
        assert!(out.force_i.x == 0.0 && out.force_i.y == 0.0);
        assert!(s.normal_force < 0.0, "tension is negative normal force");
    }
    let u = broke_at.expect("bond broke");
    let f_break = b.normal_stiffness_per_area * a * u;
    let du = v * dt;
    assert!(
        f_break / a > b.normal_strength * (1.0 - 1e-12)
            && f_break / a <= b.normal_strength + b.normal_stiffness_per_area * du,
        "σ at breakage {} vs σ_max {}",
        f_break / a,
        b.normal_strength
    );
    assert!(s.broken);
    let again = b.update(&mut s, &bond_kin(r, 2.0 * r), dt);
    assert_eq!(again.force_i, Vec3::zeros(), "a broken bond stays broken");
    // Compression is resisted but does not break the bond at the same strain.
    let mut c = BondState::default();
    for step in 1..=2000 {
        let mut k = bond_kin(r, 2.0 * r - 1e-6 * step as f64);
        k.v_rel = -Vec3::z() * 1.0;
        let out = b.update(&mut c, &k, 1e-6);
        assert!(!out.broke && out.force_i.z > 0.0);
    }
}

#[test]
fn bond_shear_breaks_at_the_shear_strength() {
    let b = ParallelBond {
        shear_stiffness_per_area: 1e9,
        ..crop_bond()
    };
    let r: f64 = 5e-3;
    let a = PI * r * r;
    let (dt, v) = (1e-6, 1e-2);
    let mut s = BondState::default();
    let mut last = 0.0;
    let mut broke = false;
    for step in 1..=1_000_000 {
        let u = v * dt * step as f64;
        let mut k = bond_kin(r, 2.0 * r);
        k.v_rel = Vec3::x() * v;
        let out = b.update(&mut s, &k, dt);
        if out.broke {
            broke = true;
            assert!(
                last / a <= b.shear_strength && (last + 1e9 * a * v * dt) / a > b.shear_strength
            );
            break;
        }
        assert!(
            close(-out.force_i.x, 1e9 * a * u, 1e-9),
            "F_t = −S_t A Δu_t"
        );
        // The shear force at the bond point gives the torque −l n × F on each sphere.
        let lever = r;
        assert!(close(out.torque_i.y, -lever * out.force_i.x, 1e-12));
        assert!(close(out.torque_j.y, -lever * out.force_i.x, 1e-12));
        last = -out.force_i.x;
    }
    assert!(broke);
}

#[test]
fn bond_bending_breaks_at_the_predicted_moment() {
    let b = crop_bond();
    let r: f64 = 5e-3;
    let rb = r;
    let i = PI * rb.powi(4) / 4.0;
    let m_break = b.normal_strength * i / rb;
    let (dt, w) = (1e-6, 1.0);
    let mut s = BondState::default();
    let mut last: f64 = 0.0;
    for step in 1..=1_000_000 {
        let th = w * dt * step as f64;
        let mut k = bond_kin(r, 2.0 * r);
        k.omega_rel = Vec3::x() * w;
        let out = b.update(&mut s, &k, dt);
        if out.broke {
            assert!(last <= m_break && last + b.normal_stiffness_per_area * i * w * dt > m_break);
            assert!(close(
                th,
                b.normal_strength / (b.normal_stiffness_per_area * rb),
                1e-4
            ));
            return;
        }
        assert!(
            close(-out.torque_i.x, b.normal_stiffness_per_area * i * th, 1e-9),
            "M = S_n I θ"
        );
        assert!(close(out.torque_j.x, -out.torque_i.x, 1e-15));
        last = -out.torque_i.x;
    }
    panic!("did not break in bending");
}

#[test]
fn bond_twist_breaks_at_the_shear_strength() {
    let b = crop_bond();
    let r: f64 = 5e-3;
    let j = PI * r.powi(4) / 2.0;
    let (dt, w) = (1e-6, 20.0);
    let mut s = BondState::default();
    for step in 1..=1_000_000 {
        let th = w * dt * step as f64;
        let mut k = bond_kin(r, 2.0 * r);
        k.omega_rel = Vec3::z() * w;
        let out = b.update(&mut s, &k, dt);
        if out.broke {
            assert!(close(
                th,
                b.shear_strength / (b.shear_stiffness_per_area * r),
                1e-4
            ));
            return;
        }
        assert!(close(
            -out.torque_i.z,
            b.shear_stiffness_per_area * j * th,
            1e-9
        ));
    }
    panic!("did not break in twist");
}

#[test]
fn bond_combined_tension_and_bending_break_together() {
    let b = crop_bond();
    let r: f64 = 5e-3;
    let a = PI * r * r;
    let i = PI * r.powi(4) / 4.0;
    // 60 % of the strength from tension alone, 50 % from bending alone: each survives, the
    // sum (110 %) breaks.
    let load = |tension: bool, bend: bool| {
        let mut s = BondState::default();
        let mut k = bond_kin(r, 2.0 * r);
        let dt = 1e-3;
        if tension {
            k.v_rel = Vec3::z() * (0.6 * b.normal_strength / b.normal_stiffness_per_area / dt);
        }
        if bend {
            k.omega_rel = Vec3::y()
                * (0.5 * b.normal_strength * i / r / (b.normal_stiffness_per_area * i) / dt);
        }
        let out = b.update(&mut s, &k, dt);
        (out.broke, s, ParallelBond::stresses(&s, r).0)
    };
    let (bt, st, sig_t) = load(true, false);
    assert!(!bt && close(sig_t, 0.6 * b.normal_strength, 1e-12));
    assert!(close(-st.normal_force / a, 0.6 * b.normal_strength, 1e-12));
    let (bb, _, sig_b) = load(false, true);
    assert!(!bb && close(sig_b, 0.5 * b.normal_strength, 1e-12));
    assert!(load(true, true).0, "combined stress 1.1 σ_max breaks");
}

#[test]
fn bond_rigid_rotation_of_the_pair_loads_nothing_and_carries_the_stored_force() {
    let b = crop_bond();
    let r: f64 = 5e-3;
    let d = 2.0 * r;
    let dt = 1e-5;
    // Preload a shear force and a bending moment, then spin the bonded pair as a rigid body
    // about an axis oblique to the bond.
    let mut s = BondState::default();
    let mut k = bond_kin(r, d);
    k.v_rel = Vec3::x() * 0.01;
    k.omega_rel = Vec3::y() * 0.5;
    b.update(&mut s, &k, dt);
    let (f0, m0, fn0) = (s.shear_force, s.bend_torque, s.normal_force);
    let omega = Vec3::new(0.3, -0.4, 2.0);
    let w = omega.norm();
    let axis = omega / w;
    let rot = |v: Vec3, t: f64| {
        let (sn, cs) = (w * t).sin_cos();
        v * cs + axis.cross(&v) * sn + axis * axis.dot(&v) * (1.0 - cs)
    };
    let steps = 20_000; // 0.2 s, ~0.4 turns
    for step in 1..=steps {
        let t = dt * step as f64;
        let n = rot(Vec3::z(), t);
        let k = BondKinematics {
            normal: n,
            distance: d,
            radius_i: r,
            radius_j: r,
            v_rel: Vec3::zeros(), // rigid motion: the bond point does not move relative
            omega_rel: Vec3::zeros(),
            spin: omega,
        };
        let out = b.update(&mut s, &k, dt);
        assert!(!out.broke);
        assert!(s.shear_force.dot(&n).abs() <= 1e-12 * f0.norm());
    }
    let t = dt * steps as f64;
    // Rotation by the frame: first-order (per-step) error only.
    assert!(
        (s.shear_force - rot(f0, t)).norm() <= 1e-4 * f0.norm(),
        "{:?} vs {:?}",
        s.shear_force,
        rot(f0, t)
    );
    assert!((s.bend_torque - rot(m0, t)).norm() <= 1e-4 * m0.norm());
    assert!(
        close(s.shear_force.norm(), f0.norm(), 1e-12),
        "magnitude kept"
    );
    assert_eq!(s.normal_force, fn0);
}

#[test]
fn bond_forces_balance_linear_and_angular_momentum() {
    let b = crop_bond();
    let (ri, rj) = (4e-3, 6e-3);
    let d = 9.5e-3;
    let n = Vec3::new(0.2, -0.3, 0.9).normalize();
    let mut s = BondState::default();
    let k = BondKinematics {
        normal: n,
        distance: d,
        radius_i: ri,
        radius_j: rj,
        v_rel: Vec3::new(0.01, 0.02, -0.005),
        omega_rel: Vec3::new(0.3, -0.2, 0.4),
        spin: Vec3::new(0.1, 0.0, 0.2),
    };
    for _ in 0..10 {
        let out = b.update(&mut s, &k, 1e-5);
        assert!(!out.broke);
        // j gets −force_i; total torque about the origin with x_i − x_j = d n vanishes.
        let total = out.torque_i + out.torque_j + (n * d).cross(&out.force_i);
        assert!(total.norm() <= 1e-12 * (out.force_i.norm() * d + out.torque_i.norm()));
    }
    // R_B = λ min(R_i, R_j).
    assert_eq!(b.radius(ri, rj), 4e-3);
    let half = ParallelBond {
        disk_scale: 0.5,
        ..b
    };
    assert_eq!(half.radius(ri, rj), 2e-3);
    assert!(b.validate().is_ok());
    assert!(ParallelBond {
        disk_scale: 0.0,
        ..b
    }
    .validate()
    .is_err());
}

/// Integrates the relative motion of two equal bonded spheres (mass m each) pushed apart at
/// v0 with step dt, checking kinetic + bond energy against the initial one to `energy_tol`;
/// returns (largest |extension|, time of the first return through zero).
fn bonded_oscillator(
    b: &ParallelBond,
    r: f64,
    m: f64,
    v0: f64,
    dt: f64,
    steps: usize,
    energy_tol: f64,
) -> (f64, f64) {
    let m_eff = m / 2.0;
    let (mut u, mut v) = (0.0f64, v0); // extension, its rate
    let mut s = BondState::default();
    let mut f = 0.0;
    let mut umax: f64 = 0.0;
    let mut t_cross = f64::NAN;
    for step in 1..=steps {
        let vh = v + 0.5 * dt * f / m_eff;
        u += vh * dt;
        let mut k = bond_kin(r, 2.0 * r + u);
        k.v_rel = Vec3::z() * vh;
        let out = b.update(&mut s, &k, dt);
        assert!(!out.broke);
        f = out.force_i.z;
        v = vh + 0.5 * dt * f / m_eff;
        umax = umax.max(u.abs());
        let energy = 0.5 * m_eff * v * v + b.stored_energy(&s, b.radius(r, r));
        assert!(
            close(energy, 0.5 * m_eff * v0 * v0, energy_tol),
            "energy {energy}"
        );
        if t_cross.is_nan() && step > 1 && u <= 0.0 {
            // Linear interpolation of the zero crossing inside the last step.
            t_cross = (step as f64 - (-u) / (vh * dt).abs()) * dt;
        }
    }
    (umax, t_cross)
}

#[test]
fn bond_oscillation_period_and_critical_time_step() {
    // The relative motion oscillates with ω = √(S_n A/m*), and the bound
    // 0.2·2π√(m/(S_n A)) integrates it stably.
    let b = crop_bond();
    let r: f64 = 5e-3;
    let m = 1184.0 * 4.0 / 3.0 * PI * r.powi(3);
    let a = PI * r * r;
    let dt_c = b.critical_time_step(m, r);
    assert!(close(dt_c, 0.2 * 2.0 * PI * (m / (1e9 * a)).sqrt(), 1e-14));
    let omega = (1e9 * a / (m / 2.0)).sqrt();
    let v0 = 1e-3;
    let (umax, half_period) = bonded_oscillator(&b, r, m, v0, dt_c / 200.0, 1000, 1e-3);
    let mut s = BondState::default();
    let mut k = bond_kin(r, 2.0 * r);
    k.v_rel = Vec3::z() * 1e-3;
    b.update(&mut s, &k, 1.0);
    let want = 0.5 * 1e9 * a * 1e-6;
    assert!(close(b.stored_energy(&s, r), want, 1e-12), "½ S_n A u²");
    assert!(
        close(umax, v0 / omega, 1e-4),
        "amplitude {umax} vs {}",
        v0 / omega
    );
    assert!(
        close(half_period, PI / omega, 1e-4),
        "half period {half_period} vs {}",
        PI / omega
    );
    // At the bound itself: bounded over ~100 periods.
    let (umax, _) = bonded_oscillator(&b, r, m, v0, dt_c, 400, f64::INFINITY);
    assert!(
        umax < 3.0 * v0 / omega,
        "stable at the critical step: {umax}"
    );
}

// ---------------------------------------------------------------- per-pair cohesion

/// A pair's `cohesion_scale` multiplies the law's cohesion for that pair only: JKR's pull-off
/// force and reach, and linear cohesion's force, follow it; 0 leaves the bare normal part.
#[test]
fn per_pair_cohesion_scale_multiplies_the_laws_cohesion() {
    let lw = jkr_law(10.0);
    let j = jkr(10.0);
    let hertz_only = law(hertz(), TangentialModel::None, CohesionModel::None);
    let mut scaled = loam();
    for s in [0.0, 0.25, 1.0] {
        scaled.cohesion_scale = s;
        assert!(close(j.gamma(&scaled), 10.0 * s, 1e-15));
        assert!(
            close(
                j.pull_out_force(R_EFF, &scaled),
                s * j.pull_out_force(R_EFF, &loam()),
                1e-15
            ) || s == 0.0 && j.pull_out_force(R_EFF, &scaled) == 0.0
        );
        let d = 2e-6;
        let mut h = ContactHistory::default();
        let f = lw.evaluate(&kin(d, 0.0), &scaled, &mut h, 1e-6).normal;
        let fh = hertz_only
            .evaluate(&kin(d, 0.0), &scaled, &mut ContactHistory::default(), 1e-6)
            .normal;
        if s == 0.0 {
            assert!(close(f, fh, 1e-12), "scale 0 is Hertz: {f} vs {fh}");
            assert_eq!(lw.max_gap(&scaled, R_EFF), 0.0);
        } else {
            assert!(f < fh, "scale {s}: JKR attracts ({f} vs Hertz {fh})");
            assert!(lw.max_gap(&scaled, R_EFF) > 0.0);
        }
    }
    // Linear cohesion: half the scale, half the attraction.
    let p = clay(0.467);
    let lin = law(
        hertz(),
        TangentialModel::None,
        CohesionModel::Linear(LinearCohesion {
            energy_density: 20_965.7,
            area: CohesionArea::V2,
        }),
    );
    let mut half = p;
    half.cohesion_scale = 0.5;
    let d = 2e-5;
    let pull = |q: &PairParams| {
        hertz_only
            .evaluate(&kin(d, 0.0), q, &mut ContactHistory::default(), 1e-6)
            .normal
            - lin
                .evaluate(&kin(d, 0.0), q, &mut ContactHistory::default(), 1e-6)
                .normal
    };
    assert!(close(pull(&half), 0.5 * pull(&p), 1e-12));
}

/// The pair table reads `cohesion_scale` (default 1, negative rejected with its name).
#[test]
fn pair_table_reads_cohesion_scale() {
    let set = dem_core::soils::MaterialSet::builtin("sandy-loam").unwrap();
    let t = set.table().unwrap();
    let (soil, steel) = (t.id("soil").unwrap(), t.id("steel").unwrap());
    assert_eq!(t.pair(soil, soil).cohesion_scale, 1.0);
    let mut pairs = set.pairs.clone();
    let e = pairs
        .iter_mut()
        .find(|e| {
            e.materials.contains(&"steel".to_string()) && e.materials.contains(&"soil".to_string())
        })
        .unwrap();
    e.coefficients.cohesion_scale = 0.0;
    let t0 = dem_core::material::MaterialTable::new(set.materials.clone(), &pairs).unwrap();
    assert_eq!(t0.pair(steel, soil).cohesion_scale, 0.0);
    assert_eq!(t0.pair(soil, soil).cohesion_scale, 1.0);
    pairs[0].coefficients.cohesion_scale = -1.0;
    let err = dem_core::material::MaterialTable::new(set.materials.clone(), &pairs)
        .unwrap_err()
        .to_string();
    assert!(err.contains("cohesion_scale"), "{err}");
}
