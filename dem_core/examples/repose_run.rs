//! Runs the cylinder-lift angle-of-repose rig once with sandy-loam Hertz–Mindlin parameters.
use dem_core::contact::{ContactLaw, ElasticPlasticRolling, RollingModel};
use dem_core::material::{Material, PairCoefficients};
use dem_core::repose::CylinderLift;
fn main() {
    let mut soil = Material::new("soil", 2600.0, 2.0 * 1.7e7 * 1.3, 0.3);
    soil.defaults = PairCoefficients {
        restitution: 0.6,
        friction: 0.45,
        rolling_friction: 0.18,
        cohesion_scale: 1.0,
    };
    let mut steel = Material::new("steel", 7865.0, 2.0 * 7.9e10 * 1.3, 0.3);
    steel.defaults = PairCoefficients {
        restitution: 0.6,
        friction: 0.45,
        rolling_friction: 0.18,
        cohesion_scale: 1.0,
    };
    let law = ContactLaw {
        rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
        ..ContactLaw::default()
    };
    let rig = CylinderLift {
        particles: std::env::args()
            .nth(1)
            .map(|s| s.parse().unwrap())
            .unwrap_or(1500),
        ..CylinderLift::default()
    };
    let t = std::time::Instant::now();
    let r = rig.run(law, soil, steel, &[]).unwrap();
    println!("{:?}\n{:.1} s", r, t.elapsed().as_secs_f64());
}
