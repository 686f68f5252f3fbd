//! Soil-bin generation: target bulk density, rest, save and reload.

use dem_core::contact::{ContactLaw, ElasticPlasticRolling, RollingModel};
use dem_core::material::{Material, MaterialTable, PairCoefficients};
use dem_core::soil_bin::{Compaction, Layer, SoilBin, SoilBinSpec};

#[test]
fn a_layered_bin_reaches_its_target_density_at_rest_and_reloads_identically() {
    let mut top = Material::new("topsoil", 2600.0, 2.0 * 1.7e7 * 1.3, 0.3);
    top.defaults = PairCoefficients {
        restitution: 0.6,
        friction: 0.45,
        rolling_friction: 0.18,
        cohesion_scale: 1.0,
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

#[test]
fn a_bin_with_plants_keeps_them_bonded_at_tuber_depth_under_the_topsoil() {
    use dem_core::bond::ParallelBond;
    use dem_core::crop::{CropMaterials, PlantSpec};
    use dem_core::soil_bin::CropLayer;
    let set = dem_core::soils::MaterialSet::builtin("sandy-loam").unwrap();
    let table = set.table().unwrap();
    let id = |n: &str| table.id(n).unwrap();
    // Hertz–Mindlin without the JKR part keeps this generation test fast; the plants are the point.
    let law = ContactLaw {
        cohesion: Default::default(),
        ..set.contact
    };
    let spec = SoilBinSpec {
        length: 0.3,
        width: 0.3,
        layers: vec![
            Layer {
                material: id("soil"),
                thickness: 0.09,
            },
            Layer {
                material: id("soil"),
                thickness: 0.06,
            },
        ],
        base_radius: 0.008,
        target_bulk_density: None,
        max_settle_s: 0.5,
        crop: Some(CropLayer {
            after_layer: 0,
            plant: PlantSpec {
                root_length: 0.04,
                stem_length: 0.1,
                ..PlantSpec::default()
            },
            spacing: [0.3, 0.3],
            tuber_depth: 0.07,
            materials: CropMaterials {
                tuber: id("tuber"),
                root: id("root"),
                stem: id("stem"),
            },
            bond: set.bonds.unwrap_or(ParallelBond {
                normal_stiffness_per_area: 1e9,
                shear_stiffness_per_area: 2.5e7,
                normal_strength: 1.3e6,
                shear_strength: 1.15e6,
                disk_scale: 1.0,
            }),
            seed: 3,
        }),
        ..SoilBinSpec::default()
    };
    let bin = spec.generate(law, &table).unwrap();
    assert!(!bin.bonds.is_empty());
    let tuber: Vec<f64> = bin
        .particles
        .iter()
        .filter(|p| p.material == id("tuber"))
        .map(|p| p.pos.z)
        .collect();
    assert_eq!(tuber.len(), 7, "one plant's tuber");
    let tz = tuber.iter().sum::<f64>() / 7.0;
    // Tuber at its depth below the surface (within a couple of grain sizes), covered by topsoil.
    assert!(
        (bin.surface - tz - 0.07).abs() < 0.03,
        "tuber centre {tz}, surface {}",
        bin.surface
    );
    let above = bin
        .particles
        .iter()
        .filter(|p| p.material == id("soil") && p.pos.z > tz + 0.03)
        .count();
    assert!(above > 100, "no topsoil over the tuber");
    // Reload keeps the bonds.
    let back = SoilBin::from_text(&bin.to_text()).unwrap();
    assert_eq!(back.bonds, bin.bonds);
}

/// The sandy loam (Hertz–Mindlin, elastic–plastic rolling, JKR) under a lid at full friction
/// compresses elastically and springs back (this bin gains ~15 kg/m³ a press). At lowered
/// friction its grains rearrange and keep the target density.
#[test]
fn pressing_the_sandy_loam_at_lowered_friction_reaches_its_target() {
    let set = dem_core::soils::MaterialSet::builtin("sandy-loam").unwrap();
    let table = set.table().unwrap();
    let spec = |press_friction: f64| SoilBinSpec {
        length: 0.25,
        width: 0.25,
        layers: vec![Layer {
            material: table.id("soil").unwrap(),
            thickness: 0.12,
        }],
        base_radius: 0.01,
        target_bulk_density: Some(1536.0),
        compaction: Compaction::LowFriction {
            friction: press_friction,
        },
        ..SoilBinSpec::default()
    };
    let bin = spec(0.2).generate(set.contact, &table).unwrap();
    assert!(
        (bin.bulk_density - 1536.0).abs() / 1536.0 < 0.005,
        "at press friction 0.2: {} kg/m³",
        bin.bulk_density
    );
    // Every press let go of the bed before the lid was taken away (a lid parked while
    // pressed flung the top grains).
    assert_eq!(
        bin.lid_load_at_release_n, 0.0,
        "lid taken away while pressed"
    );
    let err = spec(0.0)
        .generate(set.contact, &table)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("press friction") && err.contains("(0, 1]"),
        "{err}"
    );
    let err = SoilBinSpec {
        target_bulk_density: Some(f64::NAN),
        ..spec(0.2)
    }
    .generate(set.contact, &table)
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("target bulk density") && err.contains("positive"),
        "{err}"
    );
}
