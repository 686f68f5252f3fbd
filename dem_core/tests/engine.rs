//! Engine-level validation: energy conservation, rolling friction, sphere–mesh contact,
//! the settled bed at rest, determinism across thread counts, history across rebuilds.

use dem_core::bench_case;
use dem_core::contact::{
    ConstantTorqueRolling, ContactLaw, ElasticPlasticRolling, HertzNormal, NormalModel,
    RollingModel, TangentialModel,
};
use dem_core::domain::Domain;
use dem_core::input::parse_xyzr;
use dem_core::material::{Material, MaterialTable, PairCoefficients};
use dem_core::mesh::TriMesh;
use dem_core::particles::ParticleInit;
use dem_core::simulation::{Simulation, SimulationBuilder, TimeStep};
use dem_core::wall::Wall;
use dem_core::Vec3;
use std::io::Cursor;

const BED: &str = include_str!("../../data/bench/bed_settled.xyzr");
const BLADE: &[u8] = include_bytes!("../../data/bench/blade.stl");

fn soil(e: f64, rest: f64, mu: f64, mur: f64) -> Material {
    let mut m = Material::new("soil", 2600.0, e, 0.3);
    m.defaults = PairCoefficients {
        restitution: rest,
        friction: mu,
        rolling_friction: mur,
        cohesion_scale: 1.0,
    };
    m
}

fn boxed(lo: [f64; 3], hi: [f64; 3]) -> Domain {
    Domain {
        lo,
        hi,
        periodic: [false; 3],
    }
}

/// A gas of elastic, frictionless spheres bouncing in a closed box under gravity.
fn elastic_gas(fraction: f64) -> Simulation {
    let m = soil(1e7, 1.0, 0.0, 0.0);
    let table = MaterialTable::new(vec![m], &[]).unwrap();
    let law = ContactLaw {
        normal: NormalModel::Hertz(HertzNormal { clipped: false }),
        tangential: TangentialModel::None,
        rolling: RollingModel::None,
        cohesion: Default::default(),
    };
    let mut ps = Vec::new();
    let mut id = 0;
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..3 {
                let pos = Vec3::new(
                    0.015 + 0.022 * i as f64,
                    0.015 + 0.022 * j as f64,
                    0.015 + 0.022 * k as f64,
                );
                // Deterministic pseudo-random velocities.
                let s = (id as f64 * 12.9898).sin() * 43758.5453;
                let v = Vec3::new(s.fract(), (s * 1.7).fract(), (s * 2.3).fract()) * 1.0;
                ps.push(ParticleInit {
                    vel: v,
                    ..ParticleInit::at_rest(id, pos, 0.008 + 0.002 * ((id % 3) as f64) / 2.0, 0)
                });
                id += 1;
            }
        }
    }
    let l = 0.1;
    SimulationBuilder::new(table, law, boxed([0.0; 3], [l, l, l]))
        .time_step(TimeStep::RayleighFraction(fraction))
        .particles(ps)
        .wall(Wall::plane("z0", Vec3::zeros(), Vec3::z(), 0))
        .wall(Wall::plane("z1", Vec3::new(0.0, 0.0, l), -Vec3::z(), 0))
        .wall(Wall::plane("x0", Vec3::zeros(), Vec3::x(), 0))
        .wall(Wall::plane("x1", Vec3::new(l, 0.0, 0.0), -Vec3::x(), 0))
        .wall(Wall::plane("y0", Vec3::zeros(), Vec3::y(), 0))
        .wall(Wall::plane("y1", Vec3::new(0.0, l, 0.0), -Vec3::y(), 0))
        .build()
        .unwrap()
}

fn max_energy_error(mut sim: Simulation, duration: f64) -> f64 {
    let e0 = sim.energy().total();
    let mut worst: f64 = 0.0;
    let n = (duration / sim.dt()).round() as u64;
    for _ in 0..n {
        sim.step().unwrap();
        worst = worst.max((sim.energy().total() - e0).abs());
    }
    let kin = sim.energy().translational + sim.energy().rotational;
    assert!(kin > 0.0);
    worst / e0.abs().max(kin)
}

#[test]
fn elastic_frictionless_system_conserves_energy_better_with_smaller_steps() {
    let coarse = max_energy_error(elastic_gas(0.2), 0.15);
    let fine = max_energy_error(elastic_gas(0.05), 0.15);
    assert!(coarse < 5e-3, "energy error {coarse} at 20 % Rayleigh");
    assert!(
        fine < 0.35 * coarse,
        "error does not shrink with dt: {coarse} -> {fine}"
    );
}

fn rolling_sphere(rolling: RollingModel, mur: f64) -> (f64, f64) {
    let r = 0.01;
    let table = MaterialTable::new(vec![soil(1e7, 0.5, 0.5, mur)], &[]).unwrap();
    let law = ContactLaw {
        normal: NormalModel::Hertz(HertzNormal { clipped: false }),
        tangential: TangentialModel::default(),
        rolling,
        cohesion: Default::default(),
    };
    let v0 = 1.0;
    let mut sim = SimulationBuilder::new(table, law, boxed([-1.0, -0.1, -0.1], [2.0, 0.1, 0.1]))
        .time_step(TimeStep::RayleighFraction(0.2))
        .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 0))
        .particles([ParticleInit {
            vel: Vec3::new(v0, 0.0, 0.0),
            omega: Vec3::new(0.0, v0 / r, 0.0),
            ..ParticleInit::at_rest(1, Vec3::new(0.0, 0.0, r - 1.5e-5), r, 0)
        }])
        .build()
        .unwrap();
    // Let the contact settle, then measure the deceleration over 0.2 s.
    sim.run((0.05 / sim.dt()) as u64).unwrap();
    let (t0, x0) = (sim.time(), sim.particles.vel[0].x);
    sim.run((0.2 / sim.dt()) as u64).unwrap();
    let decel = (x0 - sim.particles.vel[0].x) / (sim.time() - t0);
    (decel, (5.0 / 7.0) * mur * 9.81)
}

#[test]
fn rolling_friction_decelerates_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    for model in [
        RollingModel::ConstantTorque(ConstantTorqueRolling {}),
        RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
    ] {
        let (a, expect) = rolling_sphere(model, 0.1);
        assert!(
            (a - expect).abs() / expect < 0.03,
            "{}: deceleration {a} vs {expect}",
            model.name()
        );
    }
    // And without rolling resistance it keeps rolling.
    let (a, _) = rolling_sphere(RollingModel::None, 0.1);
    assert!(a.abs() < 1e-3, "free rolling decelerates at {a}");
}

/// A flat square plate of 2·n² triangles, as ASCII STL text, at height z.
fn plate_stl(n: usize, size: f64, z: f64) -> String {
    let mut s = String::from("solid plate\n");
    let h = size / n as f64;
    let x0 = -size / 2.0;
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (x0 + i as f64 * h, x0 + j as f64 * h);
            for tri in [
                [(x, y), (x + h, y), (x + h, y + h)],
                [(x, y), (x + h, y + h), (x, y + h)],
            ] {
                s += "facet normal 0 0 1\n outer loop\n";
                for (a, b) in tri {
                    s += &format!("  vertex {a:e} {b:e} {z:e}\n");
                }
                s += " endloop\nendfacet\n";
            }
        }
    }
    s + "endsolid plate\n"
}

fn on_surface(mesh: bool, vel: Vec3, omega: Vec3, mu: f64) -> Vec<(Vec3, Vec3)> {
    let r = 0.01;
    let table = MaterialTable::new(vec![soil(1e7, 0.6, mu, 0.05)], &[]).unwrap();
    let law = ContactLaw {
        normal: NormalModel::Hertz(HertzNormal { clipped: false }),
        tangential: TangentialModel::default(),
        rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
        cohesion: Default::default(),
    };
    let wall = if mesh {
        let m = TriMesh::read_stl(&mut Cursor::new(plate_stl(16, 0.4, 0.0).into_bytes())).unwrap();
        Wall::mesh("plate", m, 0, None)
    } else {
        Wall::plane("plate", Vec3::zeros(), Vec3::z(), 0)
    };
    let mut sim = SimulationBuilder::new(table, law, boxed([-0.3, -0.3, -0.1], [0.3, 0.3, 0.3]))
        .time_step(TimeStep::Fixed(2e-5))
        .wall(wall)
        .particles([ParticleInit {
            vel,
            omega,
            ..ParticleInit::at_rest(1, Vec3::new(-0.07, -0.0321, 0.03), r, 0)
        }])
        .build()
        .unwrap();
    let mut traj = Vec::new();
    for _ in 0..8000 {
        sim.step().unwrap();
        traj.push((sim.particles.pos[0], sim.particles.vel[0]));
    }
    traj
}

#[test]
fn sphere_bounces_and_rolls_identically_on_an_stl_plate_and_a_flat_wall() {
    // Dropped obliquely with spin: bounces, then slides and rolls across many triangle edges
    // and vertices (the path crosses the plate's diagonals).
    let v = Vec3::new(0.9, 0.55, -0.5);
    let w = Vec3::new(3.0, -20.0, 1.0);
    let a = on_surface(true, v, w, 0.4);
    let b = on_surface(false, v, w, 0.4);
    let mut bounced = false;
    for ((pa, va), (pb, vb)) in a.iter().zip(&b) {
        assert!(
            (pa - pb).norm() < 1e-9,
            "positions diverge: {pa:?} vs {pb:?}"
        );
        assert!(
            (va - vb).norm() < 1e-7,
            "velocities diverge: {va:?} vs {vb:?}"
        );
        bounced |= va.z > 0.1;
    }
    assert!(bounced, "the sphere never bounced");
    let last = a.last().unwrap();
    assert!(
        last.0.x > 0.0,
        "the sphere did not travel across the plate: {:?}",
        last.0
    );
}

fn bench_bed() -> Vec<ParticleInit> {
    parse_xyzr(BED, 0).unwrap()
}

#[test]
fn settled_bed_stays_at_rest_over_5000_steps() {
    // The bed file carries positions only, so contact springs start unloaded (in LIGGGHTS
    // too): a few surface grains perched on neighbours roll off before friction and rolling
    // springs load up. The bulk must stay put, the surface must not sink, energy must not grow.
    let bed = bench_bed();
    let mut sim = bench_case::case_a(
        bed,
        bench_case::DOMAIN,
        RollingModel::from_name("epsd2").unwrap(),
    )
    .unwrap();
    let start: Vec<(u64, Vec3)> = sim
        .particles
        .id
        .iter()
        .copied()
        .zip(sim.particles.pos.iter().copied())
        .collect();
    let e0 = sim.energy();
    sim.run(5000).unwrap();
    let e1 = sim.energy();
    let p = &sim.particles;
    let mut disp: Vec<f64> = Vec::new();
    let mut mean_dz = 0.0;
    for (id, x0) in &start {
        let k = p.index_of(*id).unwrap();
        let mut d = p.pos[k] - x0;
        d.y -= (d.y / 0.2).round() * 0.2; // periodic wrap
        disp.push(d.norm());
        mean_dz += d.z / start.len() as f64;
    }
    disp.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |f: f64| disp[((disp.len() as f64 * f) as usize).min(disp.len() - 1)];
    let r_min = 4.2e-3;
    assert!(q(0.5) < 0.01 * r_min, "median displacement {} m", q(0.5));
    assert!(
        q(0.99) < 0.05 * r_min,
        "99th percentile displacement {} m",
        q(0.99)
    );
    let toppled = disp.iter().filter(|d| **d > 0.1 * r_min).count();
    assert!(
        toppled < disp.len() / 100,
        "{toppled} particles moved more than 0.1 r_min"
    );
    assert!(mean_dz.abs() < 5e-6, "bed drifted {mean_dz} m vertically");
    assert!(e1.total() < e0.total(), "energy grew: {e0:?} -> {e1:?}");
    let kinetic = e1.translational + e1.rotational;
    assert!(
        kinetic < 0.01 * e0.elastic,
        "bed still moving: kinetic {kinetic} J vs elastic {} J",
        e0.elastic
    );
}

fn snapshot(sim: &Simulation) -> Vec<(u64, [u64; 9])> {
    let p = &sim.particles;
    let mut v: Vec<(u64, [u64; 9])> = (0..p.len())
        .map(|k| {
            let b = |x: f64| x.to_bits();
            (
                p.id[k],
                [
                    b(p.pos[k].x),
                    b(p.pos[k].y),
                    b(p.pos[k].z),
                    b(p.vel[k].x),
                    b(p.vel[k].y),
                    b(p.vel[k].z),
                    b(p.omega[k].x),
                    b(p.omega[k].y),
                    b(p.omega[k].z),
                ],
            )
        })
        .collect();
    v.sort_unstable_by_key(|e| e.0);
    v
}

#[test]
fn results_are_bit_identical_for_any_thread_count() {
    // Both step kinds of `run` (one-pass and two-pass) on each thread count.
    let run = |threads: usize, one_pass: Option<bool>| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let blade = TriMesh::read_stl(&mut Cursor::new(BLADE)).unwrap();
            let mut sim = bench_case::case_b(
                bench_bed(),
                blade,
                RollingModel::from_name("epsd2").unwrap(),
            )
            .unwrap();
            sim.set_one_pass(one_pass);
            sim.run(600).unwrap();
            let f = sim.wall_load(sim.wall_index("blade").unwrap()).force;
            (snapshot(&sim), f.x.to_bits(), sim.stats().rebuilds)
        })
    };
    let one = run(1, None);
    assert!(one.2 > 1, "the run must cross neighbour rebuilds");
    assert_eq!(one, run(1, Some(false)), "1 thread, two-pass");
    for threads in [2, 3] {
        for one_pass in [Some(true), Some(false)] {
            let r = run(threads, one_pass);
            assert!(one == r, "1 vs {threads} threads, one-pass {one_pass:?}");
        }
    }
}

#[test]
fn results_are_bit_identical_on_every_simd_path() {
    // The pair loop's lane kernels (two lanes in SSE2, four with AVX2, four with AVX-512's
    // registers) against each other, on both laws with a lane form: the benchmark's
    // Hertz–Mindlin (case B, the blade cutting) and the clay's hysteretic law with cohesion
    // (the bench bed thrown down onto the floor, so contacts load, unload and slide).
    use dem_core::contact::{
        CohesionArea, CohesionModel, HystereticNormal, LinearCohesion, MindlinTangential,
        TangentialForm,
    };
    use dem_core::simulation::SimdLimit;
    let hertz_mindlin = || {
        let blade = TriMesh::read_stl(&mut Cursor::new(BLADE)).unwrap();
        bench_case::case_b(
            bench_bed(),
            blade,
            RollingModel::from_name("epsd2").unwrap(),
        )
        .unwrap()
    };
    let clay = || {
        let mut m = soil(5e7, 0.3, 0.5, 0.2);
        m.yield_strength = 2e6;
        let law = ContactLaw {
            normal: NormalModel::Hysteretic(HystereticNormal {
                stiffness_factor: None,
                damping_factor: 0.5,
            }),
            tangential: TangentialModel::Mindlin(MindlinTangential {
                form: TangentialForm::Incremental,
            }),
            rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
            cohesion: CohesionModel::Linear(LinearCohesion {
                energy_density: 3e5,
                area: CohesionArea::V2,
            }),
        };
        let bed: Vec<ParticleInit> = bench_bed()
            .into_iter()
            .map(|p| ParticleInit {
                vel: Vec3::new(0.1, 0.0, -0.5),
                ..p
            })
            .collect();
        SimulationBuilder::new(
            MaterialTable::new(vec![m], &[]).unwrap(),
            law,
            bench_case::DOMAIN,
        )
        .skin(1e-3)
        .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 0))
        .particles(bed)
        .build()
        .unwrap()
    };
    for (name, make) in [
        ("Hertz-Mindlin", &hertz_mindlin as &dyn Fn() -> Simulation),
        ("clay", &clay),
    ] {
        let run = |limit: SimdLimit| {
            let mut sim = make();
            sim.set_simd_limit(limit);
            sim.run(400).unwrap();
            let f = sim.wall_load(0).force;
            (snapshot(&sim), f.map(f64::to_bits), sim.stats().rebuilds)
        };
        let best = run(SimdLimit::Best);
        assert!(best.2 > 1, "{name}: the run must cross neighbour rebuilds");
        assert!(
            best.1 != Vector3Bits::default(),
            "{name}: nothing touched the wall"
        );
        for limit in [SimdLimit::Avx2, SimdLimit::Sse2] {
            assert!(
                run(limit) == best,
                "{name}: {limit:?} differs from {:?}",
                SimdLimit::Best
            );
        }
    }
}

/// The bits of a force.
type Vector3Bits = dem_core::nalgebra::Vector3<u64>;

#[test]
fn contact_history_survives_neighbour_rebuilds() {
    // A sphere resting on a tilted plane under static friction: the tangential spring holds
    // it. Forcing many rebuilds (tiny skin) must not let it creep.
    let run = |skin: f64| {
        let table = MaterialTable::new(vec![soil(1e7, 0.5, 0.6, 0.3)], &[]).unwrap();
        let law = ContactLaw {
            rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
            ..ContactLaw::default()
        };
        let tilt = 15f64.to_radians();
        let g = Vec3::new(9.81 * tilt.sin(), 0.0, -9.81 * tilt.cos());
        let mut sim =
            SimulationBuilder::new(table, law, boxed([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]))
                .gravity(g)
                .skin(skin)
                .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 0))
                .particles([
                    ParticleInit::at_rest(1, Vec3::new(0.0, 0.0, 0.01 - 2e-6), 0.01, 0),
                    // A far-away jiggling particle drives rebuilds.
                    ParticleInit {
                        vel: Vec3::new(0.0, 0.3, 0.0),
                        ..ParticleInit::at_rest(2, Vec3::new(0.5, 0.0, 0.5), 0.01, 0)
                    },
                ])
                .build()
                .unwrap();
        sim.run(20_000).unwrap();
        let k = sim.particles.index_of(1).unwrap();
        (sim.particles.pos[k].x, sim.stats().rebuilds)
    };
    let (x_many, rebuilds) = run(1e-5);
    assert!(rebuilds > 100, "only {rebuilds} rebuilds");
    let (x_few, _) = run(5e-3);
    assert!(
        (x_many - x_few).abs() < 1e-9,
        "rebuilds changed the result: {x_many} vs {x_few}"
    );
    // Held: the springs' elastic deflection only (it would slide off without history).
    assert!(x_many.abs() < 1e-4, "sphere crept {x_many} m");
}

#[test]
fn bad_input_gives_errors_not_panics() {
    let table = MaterialTable::new(vec![soil(1e7, 0.5, 0.5, 0.0)], &[]).unwrap();
    let bad = SimulationBuilder::new(
        table.clone(),
        ContactLaw::default(),
        boxed([0.0; 3], [1.0; 3]),
    )
    .particles([ParticleInit::at_rest(
        7,
        Vec3::new(f64::NAN, 0.0, 0.0),
        0.01,
        0,
    )])
    .build();
    assert!(bad.unwrap_err().to_string().contains("particle 7"));
    let bad = SimulationBuilder::new(
        table.clone(),
        ContactLaw::default(),
        boxed([0.0; 3], [1.0; 3]),
    )
    .particles([ParticleInit::at_rest(8, Vec3::zeros(), 0.01, 3)])
    .build();
    assert!(bad.unwrap_err().to_string().contains("material index 3"));
    let tiny = Domain {
        lo: [0.0; 3],
        hi: [0.03, 1.0, 1.0],
        periodic: [true, false, false],
    };
    let bad = SimulationBuilder::new(table, ContactLaw::default(), tiny)
        .particles([ParticleInit::at_rest(9, Vec3::new(0.01, 0.5, 0.5), 0.01, 0)])
        .build();
    assert!(bad.unwrap_err().to_string().contains("periodic axis 0"));
}

#[test]
fn collisions_across_a_periodic_boundary_match_those_inside_the_box_on_every_axis() {
    let collide = |axis: usize, across: bool| {
        let table = MaterialTable::new(vec![soil(1e7, 0.5, 0.4, 0.0)], &[]).unwrap();
        let mut periodic = [false; 3];
        periodic[axis] = true;
        let d = Domain {
            lo: [0.0; 3],
            hi: [0.2; 3],
            periodic,
        };
        let r = 0.01;
        let mut e = Vec3::zeros();
        e[axis] = 1.0;
        let side = Vec3::new(0.1, 0.1, 0.1) - e * 0.1;
        let (a, b) = if across {
            (side + e * 0.185, side + e * 0.015)
        } else {
            (side + e * 0.085, side + e * 0.115)
        };
        let mut sim = SimulationBuilder::new(table, ContactLaw::default(), d)
            .gravity(Vec3::zeros())
            .particles([
                ParticleInit {
                    vel: e * 0.5 + Vec3::new(0.01, 0.02, 0.03),
                    ..ParticleInit::at_rest(1, a, r, 0)
                },
                ParticleInit {
                    vel: -e * 0.5,
                    ..ParticleInit::at_rest(2, b, r, 0)
                },
            ])
            .build()
            .unwrap();
        // Until just after the first collision (they would meet again through the wrap).
        sim.run((0.04 / sim.dt()) as u64).unwrap();
        let p = &sim.particles;
        let k = p.index_of(1).unwrap();
        (p.vel[k], p.omega[k], sim.stats().rebuilds)
    };
    for axis in 0..3 {
        let (v_in, w_in, _) = collide(axis, false);
        let (v_across, w_across, rebuilds) = collide(axis, true);
        assert!(rebuilds > 1);
        assert!(v_in[axis] < 0.0, "axis {axis}: no rebound inside the box");
        assert!(
            (v_in - v_across).norm() < 1e-9,
            "axis {axis}: {v_in:?} vs {v_across:?}"
        );
        assert!(
            (w_in - w_across).norm() < 1e-7,
            "axis {axis}: spin {w_in:?} vs {w_across:?}"
        );
    }
}

/// A falling, x- and y-periodic cloud of 6,000 spheres on a floor, contacts starting and
/// ending all the time: big enough for several blocks of the one-pass step and for pairs
/// across the x seam (partners thousands of places from their owner).
fn falling_cloud() -> Simulation {
    let r = 0.004;
    let (nx, ny, nz) = (100, 6, 10);
    let s = 2.3 * r;
    let domain = Domain {
        lo: [0.0; 3],
        hi: [nx as f64 * s, ny as f64 * s, 0.4],
        periodic: [true, true, false],
    };
    let mut p = Vec::new();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for k in 0..nx * ny * nz {
        let (i, j, l) = (k % nx, (k / nx) % ny, k / (nx * ny));
        let pos = Vec3::new(
            (i as f64 + 0.5) * s,
            (j as f64 + 0.5) * s,
            r + (l as f64) * s,
        );
        let mut q = ParticleInit::at_rest(k as u64, pos, r * (0.85 + 0.3 * rnd().abs()), 0);
        q.vel = Vec3::new(rnd(), rnd(), rnd());
        p.push(q);
    }
    let table = MaterialTable::new(vec![soil(1e7, 0.5, 0.5, 0.1)], &[]).unwrap();
    let law = ContactLaw {
        rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
        ..ContactLaw::default()
    };
    SimulationBuilder::new(table, law, domain)
        .skin(0.001)
        .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 0))
        .particles(p)
        .build()
        .unwrap()
}

#[test]
fn one_pass_runs_equal_single_steps_bit_for_bit() {
    // `run` takes the one-pass step (blocks, rings, deferred particles); `step` the
    // two-pass one. Interleaved, on several thread counts, they must agree to the bit,
    // also where contacts end while one kind of step runs and the other reads their slots.
    let pattern = [40u64, 1, 25, 3, 30, 1];
    let with = |threads: usize, fused: bool| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = falling_cloud();
            // Small for the size rule: force the one-pass step.
            sim.set_one_pass(Some(true));
            for &n in &pattern {
                if fused {
                    sim.run(n).unwrap();
                } else {
                    for _ in 0..n {
                        sim.step().unwrap();
                    }
                }
            }
            let st = sim.stats();
            (snapshot(&sim), st.rebuilds, st.pair_contacts)
        })
    };
    let reference = with(1, false);
    assert!(reference.1 > 2, "the run must cross neighbour rebuilds");
    assert!(reference.2 > 300, "only {} contacts", reference.2);
    for threads in [1, 2, 3] {
        let fused = with(threads, true);
        let first = reference.0.iter().zip(&fused.0).find(|(a, b)| a != b);
        assert!(
            first.is_none() && reference.1 == fused.1 && reference.2 == fused.2,
            "run() on {threads} threads differs from step(): first particle {first:?}, rebuilds {} vs {}, contacts {} vs {}",
            reference.1,
            fused.1,
            reference.2,
            fused.2
        );
    }
}

#[test]
fn shrinking_grains_inside_their_old_spheres_puts_no_energy_in() {
    // How the strip makes room for a plant: grains in its way shrink towards their far side.
    let mut sim = bench_case::case_a(
        bench_bed(),
        bench_case::DOMAIN,
        RollingModel::from_name("epsd2").unwrap(),
    )
    .unwrap();
    sim.run(500).unwrap();
    let p = &sim.particles;
    let z_mid = 0.5 * (p.pos.iter().map(|x| x.z).fold(f64::MAX, f64::min) + p.max_radius());
    let picked: Vec<usize> = (0..p.len())
        .filter(|&i| (p.pos[i].z - z_mid).abs() < 0.01)
        .take(60)
        .collect();
    assert!(picked.len() >= 30, "{} grains picked", picked.len());
    let shrink: Vec<(usize, Vec3, f64)> = picked
        .iter()
        .map(|&i| {
            let r = 0.6 * p.radius[i];
            (i, p.pos[i] + Vec3::new(p.radius[i] - r, 0.0, 0.0), r)
        })
        .collect();
    let expect: f64 = picked
        .iter()
        .map(|&i| p.mass[i] * (1.0 - 0.6f64.powi(3)))
        .sum();
    let ids: Vec<u64> = picked.iter().map(|&i| p.id[i]).collect();
    let e0 = sim.energy();
    let taken = sim.shrink_particles(&shrink).unwrap();
    assert!(
        (taken - expect).abs() < 1e-9 * expect,
        "{taken} vs {expect} kg"
    );
    for id in &ids {
        let k = sim.particles.index_of(*id).unwrap();
        let r = sim.particles.radius[k];
        let m = sim.particles.mass[k];
        let rho = m / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3));
        assert!(
            (rho - 2500.0).abs() < 500.0,
            "density {rho} after shrinking"
        );
    }
    sim.run(1000).unwrap();
    let e1 = sim.energy();
    // The shrunk grains lose contacts and settle a little: what that releases is elastic and
    // potential energy already stored, never more.
    assert!(e1.total() < e0.total(), "energy grew: {e0:?} -> {e1:?}");
    // Grains fall into the room made (0.4 m/s here), no faster than a fall of one diameter;
    // an overlapping insertion flings them at metres per second.
    let fastest = sim
        .particles
        .vel
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    let fall = (2.0 * 9.81 * 2.0 * sim.particles.max_radius()).sqrt();
    assert!(
        fastest < fall,
        "a grain moves at {fastest} m/s after the shrink, > {fall}"
    );

    // Growing, or moving out of the old sphere, is refused with the reason.
    let k = sim.particles.index_of(ids[0]).unwrap();
    let (c, r) = (sim.particles.pos[k], sim.particles.radius[k]);
    for (c2, r2) in [
        (c, 1.1 * r),
        (c + Vec3::new(0.5 * r, 0.0, 0.0), 0.6 * r),
        (c, -1.0),
    ] {
        let err = sim
            .shrink_particles(&[(k, c2, r2)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("inside the current one"), "{err}");
        assert_eq!(
            sim.particles.radius[k], r,
            "a refused shrink changed the grain"
        );
    }
}

#[test]
fn a_grain_flung_far_along_a_periodic_axis_is_wrapped_at_once() {
    // A blown-up grain 10^12 m out along a periodic axis: wrapping it back by adding box
    // lengths took 10^12 turns (the run hung); now it is back in the box at the next build,
    // and a grain at infinity stops the run with an error.
    let mut sim = falling_cloud();
    sim.run(5).unwrap();
    let id = sim.particles.id[17];
    sim.particles.pos[17].x = 1e12;
    sim.particles.pos[17].z = 0.35;
    sim.run(5).unwrap();
    let k = sim.particles.id.iter().position(|&i| i == id).unwrap();
    let x = sim.particles.pos[k].x;
    assert!((0.0..100.0 * 2.3 * 0.004).contains(&x), "x = {x}");
    sim.particles.vel[k] = Vec3::new(f64::NEG_INFINITY, 0.0, 0.0);
    let err = sim.run(5).expect_err("the run must stop");
    assert!(err.to_string().contains("non-finite position"), "{err}");
}
