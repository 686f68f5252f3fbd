//! Parallel bonds inside the simulation: tension to breakage at the predicted stretch,
//! bond-aware time step, and a bonded plant holding together under gravity.

use dem_core::bond::ParallelBond;
use dem_core::contact::ContactLaw;
use dem_core::crop::{CropMaterials, PlantSpec};
use dem_core::domain::Domain;
use dem_core::material::{Material, MaterialTable};
use dem_core::particles::ParticleInit;
use dem_core::simulation::{SimulationBuilder, TimeStep};
use dem_core::wall::Wall;
use dem_core::Vec3;

fn bond() -> ParallelBond {
    ParallelBond {
        normal_stiffness_per_area: 1e9,
        shear_stiffness_per_area: 2.5e7,
        normal_strength: 1.3e6,
        shear_strength: 1.15e6,
        disk_scale: 1.0,
    }
}

#[test]
fn a_pulled_bond_breaks_at_the_stretch_its_strength_allows() {
    let r = 0.005;
    let table =
        MaterialTable::new(vec![Material::new("tuber", 1184.0, 1.19e7, 0.408)], &[]).unwrap();
    let d = Domain {
        lo: [-1.0; 3],
        hi: [1.0; 3],
        periodic: [false; 3],
    };
    // Fast enough that the pair's kinetic energy can stretch the bond to its strength.
    let v = 15.0;
    let mut sim = SimulationBuilder::new(table, ContactLaw::default(), d)
        .gravity(Vec3::zeros())
        .time_step(TimeStep::Fixed(1e-7))
        .particles([
            ParticleInit {
                vel: Vec3::new(-v, 0.0, 0.0),
                ..ParticleInit::at_rest(1, Vec3::new(-r, 0.0, 0.0), r, 0)
            },
            ParticleInit {
                vel: Vec3::new(v, 0.0, 0.0),
                ..ParticleInit::at_rest(2, Vec3::new(r, 0.0, 0.0), r, 0)
            },
        ])
        .bonds(bond(), [(1, 2)])
        .build()
        .unwrap();
    let mut stretch_at_break = None;
    for _ in 0..200_000 {
        sim.step().unwrap();
        let p = &sim.particles;
        let stretch = (p.pos[0] - p.pos[1]).norm() - 2.0 * r;
        if sim.bond_counts().1 == 1 {
            stretch_at_break = Some(stretch);
            break;
        }
    }
    // σ = S_n ΔU reaches the normal strength at ΔU = σ_max / S_n (to within the stretch of
    // one step).
    let expect = 1.3e6 / 1e9;
    let got = stretch_at_break.expect("bond never broke");
    assert!(
        (got - expect).abs() / expect < 0.15,
        "broke at stretch {got} m, expected {expect} m"
    );
    // After breaking, the particles fly apart freely.
    let v_after = sim.particles.vel[0].x - sim.particles.vel[1].x;
    sim.run(1000).unwrap();
    assert!((sim.particles.vel[0].x - sim.particles.vel[1].x - v_after).abs() < 1e-12);
}

#[test]
fn a_bonded_plant_resting_on_the_floor_holds_together() {
    let mats = vec![
        Material::new("tuber", 1184.4, 1.19e7, 0.408),
        Material::new("root", 1132.0, 1.32e7, 0.38),
        Material::new("stem", 250.75, 7.3e8, 0.35),
        Material::new("steel", 7865.0, 2.05e11, 0.3),
    ];
    let table = MaterialTable::new(mats, &[]).unwrap();
    let plant = PlantSpec::default().build(
        Vec3::new(0.0, 0.0, 0.15),
        0.0,
        CropMaterials {
            tuber: 0,
            root: 1,
            stem: 2,
        },
        0,
    );
    let ids: Vec<(u64, u64)> = plant
        .bonds
        .iter()
        .map(|&(a, b)| (plant.particles[a].id, plant.particles[b].id))
        .collect();
    let n_bonds = ids.len();
    let d = Domain {
        lo: [-0.5; 3],
        hi: [0.5, 0.5, 1.0],
        periodic: [false; 3],
    };
    let mut sim = SimulationBuilder::new(table, ContactLaw::default(), d)
        .time_step(TimeStep::RayleighFraction(0.2))
        .particles(plant.particles.clone())
        .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 3))
        .bonds(bond(), ids)
        .build()
        .unwrap();
    // The bond limits the step: 20 % of the Rayleigh time would be too long for the stem.
    let stem_mass = plant
        .particles
        .iter()
        .filter(|q| q.material == 2)
        .map(|q| 250.75 * 4.0 / 3.0 * std::f64::consts::PI * q.radius.powi(3))
        .fold(f64::INFINITY, f64::min);
    let root_r = 2.75e-3;
    let root_mass = 1132.0 * 4.0 / 3.0 * std::f64::consts::PI * root_r * root_r * root_r;
    let limit = bond()
        .critical_time_step(stem_mass, 9e-3)
        .min(bond().critical_time_step(root_mass, root_r));
    assert!(
        sim.dt() <= limit * (1.0 + 1e-12),
        "dt {} ignores the bond limit {limit}",
        sim.dt()
    );
    let gap0: Vec<f64> = plant
        .bonds
        .iter()
        .map(|&(a, b)| (plant.particles[a].pos - plant.particles[b].pos).norm())
        .collect();
    sim.run((0.4 / sim.dt()) as u64).unwrap();
    let (intact, broken) = sim.bond_counts();
    assert_eq!(
        (intact, broken),
        (n_bonds, 0),
        "the plant broke up resting on the floor"
    );
    // Bonded members stay at their bonded distance.
    let p = &sim.particles;
    for (&(a, b), d0) in plant.bonds.iter().zip(&gap0) {
        let (ia, ib) = (
            p.index_of(plant.particles[a].id).unwrap(),
            p.index_of(plant.particles[b].id).unwrap(),
        );
        let change = (p.pos[ia] - p.pos[ib]).norm() - d0;
        assert!(
            change.abs() < 0.05 * p.radius[ia].min(p.radius[ib]),
            "bond {a}-{b} stretched by {change} m"
        );
    }
    // And the plant came to rest on the floor rather than falling through or flying apart.
    let zmin = (0..p.len())
        .map(|k| p.pos[k].z - p.radius[k])
        .fold(f64::INFINITY, f64::min);
    assert!(zmin > -1e-3 && zmin < 0.01, "lowest point {zmin}");
}

/// Largest speed along a free chain of `n` bonded spheres started in its highest mode
/// (neighbours moving apart and together), after `steps` steps of `step` (`None`: the
/// engine's own); returns (that speed, the step used).
fn chain_in_highest_mode(n: u64, step: Option<f64>, steps: u64) -> (f64, f64) {
    let (r, v0) = (0.005, 1e-3);
    // Soft spheres a hair apart: the bonds alone set the step, and no contact acts.
    let table = MaterialTable::new(vec![Material::new("stem", 1000.0, 1e5, 0.3)], &[]).unwrap();
    let d = Domain {
        lo: [-1.0; 3],
        hi: [1.0; 3],
        periodic: [false; 3],
    };
    let particles: Vec<ParticleInit> = (0..n)
        .map(|k| ParticleInit {
            vel: Vec3::new(if k % 2 == 0 { v0 } else { -v0 }, 0.0, 0.0),
            ..ParticleInit::at_rest(
                k,
                Vec3::new(k as f64 * (2.0 * r + 2e-4) - 0.5, 0.0, 0.0),
                r,
                0,
            )
        })
        .collect();
    let mut b = SimulationBuilder::new(table, ContactLaw::default(), d)
        .gravity(Vec3::zeros())
        .particles(particles)
        .bonds(bond(), (1..n).map(|k| (k - 1, k)));
    if let Some(dt) = step {
        b = b.time_step(TimeStep::Fixed(dt));
    }
    let mut sim = b.build().unwrap();
    let dt = sim.dt();
    sim.run(steps).unwrap();
    let vmax = sim
        .particles
        .vel
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    (vmax, dt)
}

#[test]
fn a_bonded_chain_is_stable_at_the_engines_step_and_not_at_the_single_spring_bound() {
    let r: f64 = 0.005;
    let m = 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let single = bond().critical_time_step(m, r);
    let (v, dt) = chain_in_highest_mode(20, None, 3000);
    // A chain's highest mode is 2√(S_n A/m): the step is 0.2·2π over that.
    let k = 1e9 * std::f64::consts::PI * r * r;
    let want = 0.2 * std::f64::consts::TAU / (4.0 * k / m).sqrt();
    assert!((dt - want).abs() < 1e-9 * want, "dt {dt} vs {want}");
    assert!(v < 3e-3, "bounded at the engine's step: {v} m/s");
    // The reference's single-spring bound lets the same chain blow up.
    let (v, _) = chain_in_highest_mode(20, Some(single), 3000);
    assert!(v > 1.0, "unstable at {single} s: {v} m/s");
}

#[test]
fn bonded_trimers_give_the_same_bits_on_any_thread_count() {
    // 300 bent trimers (more bonds than one parallel job takes) thrown onto a floor: bonds,
    // pair contacts and wall contacts all act, and the middle sphere's two bond forces are
    // summed in bond order whatever the threads.
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let table = MaterialTable::new(
                vec![
                    Material::new("soil", 2600.0, 1e7, 0.3),
                    Material::new("steel", 7865.0, 2.05e11, 0.3),
                ],
                &[],
            )
            .unwrap();
            let r = 0.005;
            let mut particles = Vec::new();
            let mut seed = 12345u64;
            let mut rnd = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            for k in 0..300u64 {
                let (a, b, c) = (k % 10, (k / 10) % 10, k / 100);
                let centre = Vec3::new(a as f64 * 0.035, b as f64 * 0.03, 0.02 + c as f64 * 0.03);
                let v = Vec3::new(rnd(), rnd(), rnd() - 3.0) * 0.5;
                // Arms 2r + 0.1 mm long, 35° up from a slightly random horizontal axis.
                let axis = Vec3::new(1.0, 0.3 * rnd(), 0.0).normalize();
                let (arm, up) = (2.0 * r + 1e-4, 35f64.to_radians());
                let (along, lift) = (axis * arm * up.cos(), Vec3::z() * arm * up.sin());
                for (x, id) in [
                    (centre + along + lift, 3 * k),
                    (centre, 3 * k + 1),
                    (centre - along + lift, 3 * k + 2),
                ] {
                    particles.push(ParticleInit {
                        vel: v,
                        ..ParticleInit::at_rest(id, x, r, 0)
                    });
                }
            }
            let d = Domain {
                lo: [-0.1, -0.1, -0.05],
                hi: [0.45, 0.4, 0.3],
                periodic: [false; 3],
            };
            let mut sim = SimulationBuilder::new(table, ContactLaw::default(), d)
                .particles(particles)
                .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 1))
                .bonds(
                    bond(),
                    (0..300u64).flat_map(|k| [(3 * k, 3 * k + 1), (3 * k + 1, 3 * k + 2)]),
                )
                .build()
                .unwrap();
            sim.run(3000).unwrap();

            let p = &sim.particles;
            let mut v: Vec<(u64, [u64; 6])> = (0..p.len())
                .map(|k| {
                    let (x, w) = (p.pos[k], p.omega[k]);
                    (p.id[k], [x.x, x.y, x.z, w.x, w.y, w.z].map(f64::to_bits))
                })
                .collect();
            v.sort_unstable_by_key(|e| e.0);
            let touching = sim.stats().pair_contacts + sim.stats().wall_contacts;
            (v, touching, sim.bond_counts())
        })
    };
    let one = run(1);
    assert!(
        one.1 > 100,
        "only {} contacts: the dimers must collide",
        one.1
    );
    assert_eq!(one.2, (600, 0), "bonds intact");
    for threads in [2, 3] {
        assert!(one == run(threads), "1 vs {threads} threads");
    }
}
