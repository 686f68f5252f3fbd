//! Angle of repose of the shipped sandy-loam set (Hertz–Mindlin + JKR, study parameters) in the
//! cylinder-lift rig at two particle sizes, the coarse one scaled by the coarse-graining rule.
use dem_core::packing::RadiusDistribution;
use dem_core::repose::CylinderLift;
use dem_core::soils::MaterialSet;
fn main() {
    let set = MaterialSet::builtin("sandy-loam").unwrap();
    let soil = set.materials[set.index("soil").unwrap()].clone();
    let steel = set.materials[set.index("steel").unwrap()].clone();
    let pairs: Vec<_> = set
        .pairs
        .iter()
        .filter(|p| p.materials.iter().all(|m| m == "soil" || m == "steel"))
        .cloned()
        .collect();
    let base = 0.003;
    let particles: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1200);
    for factor in [1.0f64, 1.5] {
        let law = set.contact.coarse_grained(factor);
        let rig = CylinderLift {
            cylinder_radius: 0.04,
            cylinder_height: 0.16,
            // Same rig and the same soil mass: fewer, bigger grains.
            particles: (particles as f64 / factor.powi(3)).round() as usize,
            radius: RadiusDistribution::Scaled {
                base: base * factor,
                scale: [0.5, 1.5],
            },
            ..CylinderLift::default()
        };
        let t = std::time::Instant::now();
        match rig.run(law, soil.clone(), steel.clone(), &pairs) {
            Ok(r) => println!("size factor {factor}: {} particles, angle {:.2}° ± {:.2}° (height {:.3} m), dt {:.2e} s, {} steps, {:.0} s", r.particles, r.angle.angle_deg, r.angle.spread_deg, r.angle.height_m, r.dt, r.steps, t.elapsed().as_secs_f64()),
            Err(e) => println!("size factor {factor}: {e}"),
        }
    }
}
