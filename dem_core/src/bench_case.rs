//! The `bench-case.md` benchmark: a settled bed (case A) and a vibrating inclined blade
//! (case B), built from the bed positions and the blade mesh. Shared by `twin bench`, the
//! LIGGGHTS comparison and the validation tests, so all of them run exactly one setup.

use crate::contact::{ContactLaw, RollingModel};
use crate::domain::Domain;
use crate::material::{Material, MaterialTable, PairCoefficients};
use crate::mesh::TriMesh;
use crate::motion::{PrescribedMotion, TimeFunction, Translation};
use crate::particles::ParticleInit;
use crate::simulation::{SimError, Simulation, SimulationBuilder, TimeStep};
use crate::wall::Wall;
use nalgebra::Vector3;

type Vec3 = Vector3<f64>;

/// Time step of the benchmark, s (19.7 % of the Rayleigh time).
pub const DT: f64 = 3.2e-5;
/// Verlet skin of the benchmark, m.
pub const SKIN: f64 = 2.5e-3;
/// Box of the benchmark.
pub const DOMAIN: Domain = Domain {
    lo: [0.0, 0.0, 0.0],
    hi: [0.5, 0.2, 0.3],
    periodic: [false, true, false],
};

/// The single material of the benchmark.
pub fn material() -> Material {
    let mut m = Material::new("bed", 2600.0, 5.2e7, 0.3);
    m.defaults = PairCoefficients {
        restitution: 0.6,
        friction: 0.45,
        rolling_friction: 0.18,
        cohesion_scale: 1.0,
    };
    m
}

/// Copies of the bed side by side in y (`ny`) and x (`nx`), for the scaling benchmark; the
/// box grows with them. Returns the particles and the box.
pub fn replicate(bed: &[ParticleInit], nx: usize, ny: usize) -> (Vec<ParticleInit>, Domain) {
    let l = Vec3::new(DOMAIN.hi[0], DOMAIN.hi[1], DOMAIN.hi[2]);
    let mut out = Vec::with_capacity(bed.len() * nx * ny);
    let mut id = 0;
    for ix in 0..nx {
        for iy in 0..ny {
            for p in bed {
                let mut q = *p;
                q.pos += Vec3::new(ix as f64 * l.x, iy as f64 * l.y, 0.0);
                q.id = id;
                id += 1;
                out.push(q);
            }
        }
    }
    let mut d = DOMAIN;
    d.hi[0] *= nx as f64;
    d.hi[1] *= ny as f64;
    (out, d)
}

fn builder(rolling: RollingModel, domain: Domain) -> Result<SimulationBuilder, SimError> {
    let mats = MaterialTable::new(vec![material()], &[])?;
    let law = ContactLaw::liggghts_bench(rolling);
    let b = SimulationBuilder::new(mats, law, domain)
        .time_step(TimeStep::Fixed(DT))
        .skin(SKIN)
        .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 0))
        .wall(Wall::plane("left", Vec3::zeros(), Vec3::x(), 0))
        .wall(Wall::plane(
            "right",
            Vec3::new(domain.hi[0], 0.0, 0.0),
            -Vec3::x(),
            0,
        ));
    Ok(b)
}

/// Case A: the settled bed at rest.
pub fn case_a(
    bed: Vec<ParticleInit>,
    domain: Domain,
    rolling: RollingModel,
) -> Result<Simulation, SimError> {
    builder(rolling, domain)?.particles(bed).build()
}

/// Which particles case B deletes: centres within 6 mm of the blade plate (a slab |d| < 6 mm
/// around the plate's plane, extended 6 mm past its edges).
pub fn blade_clearance(bed: &[ParticleInit], blade: &TriMesh) -> Vec<bool> {
    let v = blade.vertices();
    let [a, b, c] = blade.triangles()[0];
    let (a, b, c) = (v[a as usize], v[b as usize], v[c as usize]);
    let n = (b - a).cross(&(c - a)).normalize();
    let w_axis = Vec3::y();
    let u_axis = n.cross(&w_axis).normalize();
    let (mut umin, mut umax, mut wmin, mut wmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in v {
        let r = p - a;
        umin = umin.min(r.dot(&u_axis));
        umax = umax.max(r.dot(&u_axis));
        wmin = wmin.min(r.dot(&w_axis));
        wmax = wmax.max(r.dot(&w_axis));
    }
    const GAP: f64 = 0.006;
    bed.iter()
        .map(|p| {
            let r = p.pos - a;
            let (u, w, d) = (r.dot(&u_axis), r.dot(&w_axis), r.dot(&n));
            d.abs() < GAP && u > umin - GAP && u < umax + GAP && w > wmin - GAP && w < wmax + GAP
        })
        .collect()
}

/// The blade's motion: x(t) = x0 + 0.5 t + 0.005 sin(2π·10 t).
pub fn blade_motion() -> PrescribedMotion {
    PrescribedMotion {
        pivot: [0.2, 0.1, 0.15],
        translation: vec![Translation {
            direction: [1.0, 0.0, 0.0],
            functions: vec![
                TimeFunction::Constant { rate: 0.5 },
                TimeFunction::Sine {
                    amplitude: 0.005,
                    frequency: 10.0,
                    phase: 0.0,
                },
            ],
        }],
        rotation: None,
    }
}

/// Case B: the bed with the blade's slot cleared and the blade moving through it.
pub fn case_b(
    bed: Vec<ParticleInit>,
    blade: TriMesh,
    rolling: RollingModel,
) -> Result<Simulation, SimError> {
    let clear = blade_clearance(&bed, &blade);
    let kept: Vec<ParticleInit> = bed
        .into_iter()
        .zip(clear)
        .filter_map(|(p, c)| (!c).then_some(p))
        .collect();
    builder(rolling, DOMAIN)?
        .particles(kept)
        .wall(Wall::mesh(
            "blade",
            blade,
            0,
            Some(Box::new(blade_motion())),
        ))
        .build()
}
