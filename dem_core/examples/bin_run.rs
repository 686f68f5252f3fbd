//! Generates a small sandy-loam bin and prints its density (diagnostic).
use dem_core::contact::{ContactLaw, ElasticPlasticRolling, RollingModel};
use dem_core::material::{Material, MaterialTable, PairCoefficients};
use dem_core::soil_bin::{Layer, SoilBinSpec};
fn main() {
    let mut soil = Material::new("soil", 2600.0, 2.0 * 1.7e7 * 1.3, 0.3);
    soil.defaults = PairCoefficients {
        restitution: 0.6,
        friction: 0.45,
        rolling_friction: 0.18,
    };
    let steel = Material::new("steel", 7865.0, 2.0 * 7.9e10 * 1.3, 0.3);
    let table = MaterialTable::new(vec![soil, steel], &[]).unwrap();
    let law = ContactLaw {
        rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
        ..ContactLaw::default()
    };
    let spec = SoilBinSpec {
        length: 0.15,
        width: 0.15,
        layers: vec![Layer {
            material: 0,
            thickness: 0.08,
        }],
        base_radius: 0.005,
        ..SoilBinSpec::default()
    };
    let t = std::time::Instant::now();
    let bin = spec.generate(law, &table).unwrap();
    let zs: Vec<f64> = bin.particles.iter().map(|p| p.pos.z).collect();
    let mut h = [0usize; 12];
    for z in &zs {
        h[((z / 0.01).floor().clamp(-1.0, 10.0) + 1.0) as usize] += 1;
    }
    println!(
        "z histogram (1 cm bins from -1 cm): {h:?}; min z {:.4}",
        zs.iter().cloned().fold(1.0, f64::min)
    );
    let ps = &bin.particles;
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut cnt = 0;
    for i in 0..ps.len() {
        for j in 0..i {
            let mut d = ps[i].pos - ps[j].pos;
            for a in 0..2 {
                d[a] -= (d[a] / 0.15).round() * 0.15;
            }
            let o = ps[i].radius + ps[j].radius - d.norm();
            if o > 0.0 {
                worst = worst.max(o / ps[i].radius.min(ps[j].radius));
                sum += o;
                cnt += 1;
            }
        }
    }
    println!(
        "contacts {cnt}, mean overlap {:.3e} m, worst relative overlap {worst:.3}",
        sum / cnt as f64
    );
    let xs: Vec<f64> = ps.iter().map(|p| p.pos.x).collect();
    println!(
        "x range {:.4} {:.4}",
        xs.iter().cloned().fold(1.0, f64::min),
        xs.iter().cloned().fold(-1.0, f64::max)
    );
    let vol: f64 = ps
        .iter()
        .map(|p| 4.0 / 3.0 * std::f64::consts::PI * p.radius.powi(3))
        .sum();
    println!(
        "solid volume {vol:.4e} m3, mean r {:.4e}",
        ps.iter().map(|p| p.radius).sum::<f64>() / ps.len() as f64
    );
    println!(
        "{} particles, surface {:.4} m, bulk density {:.1} kg/m3, {:.1} s",
        bin.particles.len(),
        bin.surface,
        bin.bulk_density,
        t.elapsed().as_secs_f64()
    );
}
#[allow(dead_code)]
fn unused() {}
