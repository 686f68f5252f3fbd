//! Soil-bin generation: target bulk density, rest, save and reload.

use dem_core::contact::{ContactLaw, ElasticPlasticRolling, RollingModel};
use dem_core::material::{Material, MaterialTable, PairCoefficients};
use dem_core::soil_bin::{Layer, SoilBin, SoilBinSpec};

#[test]
fn a_layered_bin_reaches_its_target_density_at_rest_and_reloads_identically() {
    let mut top = Material::new("topsoil", 2600.0, 2.0 * 1.7e7 * 1.3, 0.3);
    top.defaults = PairCoefficients {
        restitution: 0.6,
        friction: 0.45,
        rolling_friction: 0.18,
    };
    let mut sub = top.clone();
    sub.name = "subsoil".into();
    let steel = Material::new("steel", 7865.0, 2.0 * 7.9e10 * 1.3, 0.3);
    let table = MaterialTable::new(vec![sub, top, steel], &[]).unwrap();
    let law = ContactLaw {
        rolling: RollingModel::ElasticPlastic(ElasticPlasticRolling {}),
        ..ContactLaw::default()
    };
    let spec = SoilBinSpec {
        length: 0.15,
        width: 0.12,
        layers: vec![
            Layer {
                material: 0,
                thickness: 0.05,
            },
            Layer {
                material: 1,
                thickness: 0.03,
            },
        ],
        base_radius: 0.005,
        target_bulk_density: Some(1536.0),
        ..SoilBinSpec::default()
    };
    let bin = spec.generate(law, &table).unwrap();
    assert!(
        (bin.bulk_density - 1536.0).abs() / 1536.0 < 0.02,
        "bulk density {}",
        bin.bulk_density
    );
    // Layers stay in order: the mean height of topsoil grains is above the subsoil's.
    let mean_z = |m: u16| {
        let v: Vec<f64> = bin
            .particles
            .iter()
            .filter(|p| p.material == m)
            .map(|p| p.pos.z)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(
        mean_z(1) > mean_z(0) + 0.02,
        "layers mixed: {} vs {}",
        mean_z(1),
        mean_z(0)
    );
    assert!(
        bin.surface > 0.06 && bin.surface < 0.11,
        "surface {}",
        bin.surface
    );
    let text = bin.to_text();
    let back = SoilBin::from_text(&text).unwrap();
    assert_eq!(back.particles.len(), bin.particles.len());
    for (a, b) in back.particles.iter().zip(&bin.particles) {
        assert_eq!(a.id, b.id);
        assert_eq!(a.material, b.material);
        assert!((a.pos - b.pos).norm() < 1e-12 && (a.radius - b.radius).abs() < 1e-15);
    }
    assert!(SoilBin::from_text("garbage").is_err());
    let truncated: String = text.lines().take(5).collect::<Vec<_>>().join("\n");
    assert!(SoilBin::from_text(&truncated)
        .unwrap_err()
        .to_string()
        .contains("no particles"));
    let no_density: String = text
        .lines()
        .filter(|l| !l.contains("bulk_density"))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(SoilBin::from_text(&no_density)
        .unwrap_err()
        .to_string()
        .contains("lacks 'bulk_density'"));
    let bad: String = text.replacen(" 0\n", " x\n", 1);
    assert!(SoilBin::from_text(&bad).is_err());
}
