//! Chung & Ooi (2011) single-contact benchmarks against closed-form Hertz theory and
//! rigid-body limits (reference `dem-models.md` §8).

use dem_core::contact::{
    ContactLaw, HertzNormal, MindlinTangential, NormalModel, RollingModel, TangentialForm,
    TangentialModel,
};
use dem_core::domain::Domain;
use dem_core::material::{Material, MaterialTable, PairCoefficients, PairEntry};
use dem_core::particles::ParticleInit;
use dem_core::simulation::{Simulation, SimulationBuilder, TimeStep};
use dem_core::wall::Wall;
use dem_core::Vec3;

fn mat(name: &str, e: f64, nu: f64, rho: f64) -> Material {
    Material::new(name, rho, e, nu)
}

fn rigid_wall() -> Material {
    let mut w = Material::new("wall", 1.0, 1.0, 0.3);
    w.rigid = true;
    w
}

fn law(clipped: bool, tangential: bool) -> ContactLaw {
    ContactLaw {
        normal: NormalModel::Hertz(HertzNormal { clipped }),
        tangential: if tangential {
            TangentialModel::Mindlin(MindlinTangential {
                form: TangentialForm::Incremental,
            })
        } else {
            TangentialModel::None
        },
        rolling: RollingModel::None,
        cohesion: Default::default(),
    }
}

fn big_box() -> Domain {
    Domain {
        lo: [-1.0, -1.0, -1.0],
        hi: [1.0, 1.0, 1.0],
        periodic: [false; 3],
    }
}

/// Closed-form Hertz impact: (δ_max, F_max, t_c) for effective quantities.
fn hertz(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> (f64, f64, f64) {
    let d = (15.0 * m_eff * v * v / (16.0 * e_eff * r_eff.sqrt())).powf(0.4);
    let f = 4.0 / 3.0 * e_eff * r_eff.sqrt() * d.powf(1.5);
    (d, f, 2.9432 * d / v)
}

struct Impact {
    max_overlap: f64,
    max_force: f64,
    duration: f64,
}

/// Runs until the contact has ended, tracking overlap and force on particle `idx_id`.
fn record_impact(
    sim: &mut Simulation,
    overlap: impl Fn(&Simulation) -> f64,
    id: u64,
    max_steps: u64,
) -> Impact {
    let mut r = Impact {
        max_overlap: 0.0,
        max_force: 0.0,
        duration: 0.0,
    };
    let mut started = false;
    let mut t_start = 0.0;
    for _ in 0..max_steps {
        sim.step().unwrap();
        let d = overlap(sim);
        let k = sim.particles.index_of(id).unwrap();
        let f = sim.particles.force[k].norm();
        if d > 0.0 {
            if !started {
                started = true;
                // Interpolate the start inside the step for a sharper duration.
                t_start = sim.time() - sim.dt();
            }
            r.max_overlap = r.max_overlap.max(d);
            r.max_force = r.max_force.max(f);
        } else if started {
            r.duration = sim.time() - sim.dt() - t_start;
            return r;
        }
    }
    panic!("contact did not end in {max_steps} steps");
}

/// Peak overlap, peak force and duration within 1 % of closed-form Hertz.
fn assert_hertz(name: &str, imp: &Impact, (dmax, fmax, tc): (f64, f64, f64)) {
    assert!(
        rel(imp.max_overlap, dmax) < 0.01,
        "{name} δmax {} vs {dmax}",
        imp.max_overlap
    );
    assert!(
        rel(imp.max_force, fmax) < 0.01,
        "{name} Fmax {} vs {fmax}",
        imp.max_force
    );
    assert!(
        rel(imp.duration, tc) < 0.01,
        "{name} tc {} vs {tc}",
        imp.duration
    );
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn test1_elastic_normal_impact_of_two_spheres() {
    for (name, e, nu, rho, f_paper) in [
        ("glass", 4.8e10, 0.2, 2800.0, 10.70e3),
        ("limestone", 2.0e10, 0.25, 2500.0, 7.108e3),
    ] {
        let mut m = mat(name, e, nu, rho);
        m.defaults = PairCoefficients {
            restitution: 1.0,
            friction: 0.35,
            rolling_friction: 0.0,
            cohesion_scale: 1.0,
        };
        let table = MaterialTable::new(vec![m.clone()], &[]).unwrap();
        let r: f64 = 0.01;
        let (dmax, fmax, tc) = hertz(
            0.5 * rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3),
            0.5 * r,
            e / (2.0 * (1.0 - nu * nu)),
            20.0,
        );
        assert!(
            rel(fmax, f_paper) < 0.002,
            "{name}: closed form {fmax} vs paper {f_paper}"
        );
        let gap = 1e-6;
        let mut sim = SimulationBuilder::new(table, law(false, true), big_box())
            .gravity(Vec3::zeros())
            .time_step(TimeStep::Fixed(tc / 2000.0))
            .particles([
                ParticleInit {
                    vel: Vec3::new(10.0, 0.0, 0.0),
                    ..ParticleInit::at_rest(1, Vec3::new(-r - gap, 0.0, 0.0), r, 0)
                },
                ParticleInit {
                    vel: Vec3::new(-10.0, 0.0, 0.0),
                    ..ParticleInit::at_rest(2, Vec3::new(r + gap, 0.0, 0.0), r, 0)
                },
            ])
            .build()
            .unwrap();
        let ov = |s: &Simulation| {
            let p = &s.particles;
            2.0 * r - (p.pos[0] - p.pos[1]).norm()
        };
        let imp = record_impact(&mut sim, ov, 1, 10_000);
        assert_hertz(name, &imp, (dmax, fmax, tc));
        // Elastic: the spheres leave with the speed they came with.
        let v = sim.particles.vel[sim.particles.index_of(1).unwrap()].x;
        assert!(rel(-v, 10.0) < 1e-3, "rebound speed {v}");
    }
}

fn sphere_on_wall(
    ball: Material,
    coeff: PairCoefficients,
    lw: ContactLaw,
    r: f64,
    vel: Vec3,
    omega: Vec3,
    dt: f64,
) -> Simulation {
    let entry = PairEntry {
        materials: [ball.name.clone(), "wall".into()],
        coefficients: coeff,
    };
    let table = MaterialTable::new(vec![ball, rigid_wall()], &[entry]).unwrap();
    SimulationBuilder::new(table, lw, big_box())
        .gravity(Vec3::zeros())
        .time_step(TimeStep::Fixed(dt))
        .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 1))
        .particles([ParticleInit {
            vel,
            omega,
            ..ParticleInit::at_rest(1, Vec3::new(0.0, 0.0, r + 1e-7), r, 0)
        }])
        .build()
        .unwrap()
}

#[test]
fn test2_elastic_impact_on_rigid_plane() {
    for (name, e, nu, rho, f_paper) in [
        ("al-alloy", 7.0e10, 0.3, 2699.0, 11.37e3),
        ("mg-alloy", 4.0e10, 0.35, 1800.0, 7.233e3),
    ] {
        let r: f64 = 0.1;
        let v = 0.2;
        let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let (dmax, fmax, tc) = hertz(m, r, e / (1.0 - nu * nu), v);
        assert!(
            rel(fmax, f_paper) < 0.002,
            "{name}: closed form {fmax} vs paper {f_paper}"
        );
        let c = PairCoefficients {
            restitution: 1.0,
            friction: 0.0,
            rolling_friction: 0.0,
            cohesion_scale: 1.0,
        };
        let mut sim = sphere_on_wall(
            mat(name, e, nu, rho),
            c,
            law(false, true),
            r,
            Vec3::new(0.0, 0.0, -v),
            Vec3::zeros(),
            tc / 2000.0,
        );
        let imp = record_impact(&mut sim, |s| r - s.particles.pos[0].z, 1, 10_000);
        assert_hertz(name, &imp, (dmax, fmax, tc));
    }
}

fn restitution_out(e_in: f64, clipped: bool) -> f64 {
    let (e, nu, rho, r, v): (f64, f64, f64, f64, f64) = (3.8e11, 0.23, 4000.0, 2.5e-3, 3.9);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let (_, _, tc) = hertz(m, r, e / (1.0 - nu * nu), v);
    let c = PairCoefficients {
        restitution: e_in,
        friction: 0.0,
        rolling_friction: 0.0,
        cohesion_scale: 1.0,
    };
    let mut sim = sphere_on_wall(
        mat("al-oxide", e, nu, rho),
        c,
        law(clipped, false),
        r,
        Vec3::new(0.0, 0.0, -v),
        Vec3::zeros(),
        tc / 1000.0,
    );
    record_impact(&mut sim, |s| r - s.particles.pos[0].z, 1, 100_000);
    sim.particles.vel[0].z / v
}

#[test]
fn test3_restitution_unclipped_equals_input_and_clipped_matches_table() {
    let clipped_table = [
        (0.1, 0.253),
        (0.2, 0.325),
        (0.3, 0.397),
        (0.4, 0.472),
        (0.5, 0.550),
        (0.6, 0.632),
        (0.7, 0.718),
        (0.8, 0.808),
        (0.9, 0.902),
        (0.95, 0.951),
    ];
    for (e_in, e_clip) in clipped_table {
        let out = restitution_out(e_in, false);
        assert!(rel(out, e_in) < 0.01, "unclipped e_in {e_in}: e_out {out}");
        let out_c = restitution_out(e_in, true);
        assert!(
            rel(out_c, e_clip) < 0.01,
            "clipped e_in {e_in}: e_out {out_c}, table {e_clip}"
        );
    }
}

#[test]
fn test4_oblique_impact_sliding_regime_matches_rigid_body_limits() {
    let (e, nu, rho, r, speed, mu, rest): (f64, f64, f64, f64, f64, f64, f64) =
        (3.8e11, 0.23, 4000.0, 2.5e-3, 3.9, 0.092, 0.98);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let c = PairCoefficients {
        restitution: rest,
        friction: mu,
        rolling_friction: 0.0,
        cohesion_scale: 1.0,
    };
    // θ_c = 32.5°: the sliding regime is above it.
    for theta_deg in [40.0f64, 50.0, 60.0, 70.0, 80.0] {
        let th = theta_deg.to_radians();
        let (vn, vt) = (speed * th.cos(), speed * th.sin());
        let (_, _, tc) = hertz(m, r, e / (1.0 - nu * nu), vn);
        let mut sim = sphere_on_wall(
            mat("al-oxide", e, nu, rho),
            c,
            law(false, true),
            r,
            Vec3::new(vt, 0.0, -vn),
            Vec3::zeros(),
            tc / 1000.0,
        );
        record_impact(&mut sim, |s| r - s.particles.pos[0].z, 1, 100_000);
        let p = &sim.particles;
        let (v, w) = (p.vel[0], p.omega[0]);
        let et = v.x / vt;
        let et_rigid = 1.0 - mu * (1.0 + rest) / th.tan();
        let w_rigid = 2.5 * mu * (1.0 + rest) * vn / r;
        // Contact-point velocity at the bottom of the sphere: v + ω × (−r ẑ).
        let vcp = v + w.cross(&Vec3::new(0.0, 0.0, -r));
        let theta_r = (vcp.x / v.z).atan();
        let theta_r_rigid = ((th.tan() - 3.5 * mu * (1.0 + rest)) / rest).atan();
        assert!(
            rel(et, et_rigid) < 0.02,
            "θ {theta_deg}: e_t {et} vs {et_rigid}"
        );
        assert!(
            rel(w.y.abs(), w_rigid) < 0.02,
            "θ {theta_deg}: ω {} vs {w_rigid}",
            w.y
        );
        assert!(
            rel(theta_r, theta_r_rigid) < 0.02,
            "θ {theta_deg}: rebound {} vs {}",
            theta_r.to_degrees(),
            theta_r_rigid.to_degrees()
        );
        // Spin sense: the sphere rolls forward (ω along +y for motion along +x).
        assert!(w.y > 0.0);
    }
}

#[test]
fn test7_opposite_spins_leave_tangential_state_unchanged() {
    let (e, nu, rho, r, v): (f64, f64, f64, f64, f64) = (7.0e10, 0.33, 2700.0, 0.1, 0.2);
    let mut m = mat("al-alloy", e, nu, rho);
    m.defaults = PairCoefficients {
        restitution: 0.5,
        friction: 0.4,
        rolling_friction: 0.0,
        cohesion_scale: 1.0,
    };
    let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let (_, _, tc) = hertz(0.5 * mass, 0.5 * r, e / (2.0 * (1.0 - nu * nu)), 2.0 * v);
    for theta_deg in [1.0f64, 10.0, 30.0, 60.0, 85.0] {
        let w0 = v / r * theta_deg.to_radians().tan();
        let table = MaterialTable::new(vec![m.clone()], &[]).unwrap();
        let mut sim = SimulationBuilder::new(table, law(false, true), big_box())
            .gravity(Vec3::zeros())
            .time_step(TimeStep::Fixed(tc / 1000.0))
            .particles([
                ParticleInit {
                    vel: Vec3::new(v, 0.0, 0.0),
                    omega: Vec3::new(0.0, 0.0, w0),
                    ..ParticleInit::at_rest(1, Vec3::new(-r - 1e-7, 0.0, 0.0), r, 0)
                },
                ParticleInit {
                    vel: Vec3::new(-v, 0.0, 0.0),
                    omega: Vec3::new(0.0, 0.0, -w0),
                    ..ParticleInit::at_rest(2, Vec3::new(r + 1e-7, 0.0, 0.0), r, 0)
                },
            ])
            .build()
            .unwrap();
        let ov = |s: &Simulation| 2.0 * r - (s.particles.pos[0] - s.particles.pos[1]).norm();
        record_impact(&mut sim, ov, 1, 100_000);
        for k in 0..2 {
            let p = &sim.particles;
            assert!(
                p.vel[k].y.abs() < 1e-12 && p.vel[k].z.abs() < 1e-12,
                "θ {theta_deg}: tangential velocity {:?}",
                p.vel[k]
            );
            assert!(
                rel(p.omega[k].z.abs(), w0) < 1e-9,
                "θ {theta_deg}: ω {:?} vs {w0}",
                p.omega[k]
            );
        }
        // The normal rebound obeys e = 0.5.
        let vx = sim.particles.vel[sim.particles.index_of(1).unwrap()].x;
        assert!(rel(-vx, 0.5 * v) < 0.01, "rebound {vx}");
    }
}
