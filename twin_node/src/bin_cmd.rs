//! `twin bin`: generate a virtual soil bin of a shipped soil (layered, compacted, settled,
//! optionally with bonded plants) and save it, so later runs load it instead of regenerating.

use anyhow::{bail, Context, Result};
use clap::Args;
use dem_core::crop::{CropMaterials, PlantSpec};
use dem_core::soil_bin::{CropLayer, Layer, SoilBinSpec};
use dem_core::soils::MaterialSet;
use std::path::PathBuf;

/// Options of `twin bin`.
#[derive(Args, Debug)]
pub struct BinArgs {
    /// Soil material set: clay or sandy-loam.
    #[arg(long, default_value = "sandy-loam")]
    soil: String,
    /// Bin size LENGTHxWIDTHxDEPTH in metres (the study: 2.5x2.5x0.4).
    #[arg(long, default_value = "0.5x0.5x0.2")]
    size: String,
    /// Base particle radius, m (radii 0.5–1.5 of it; the study does not report it).
    #[arg(long, default_value_t = 0.01)]
    base_radius: f64,
    /// Target bulk density, kg/m³. Default: the study's 1536 for the sandy loam; the clay,
    /// for which the study gives none, as it settles under gravity.
    #[arg(long)]
    bulk_density: Option<f64>,
    /// Friction while the lid compacts the bed, as a fraction of the soil's (restored before
    /// the final settle); 1 presses at full friction, which a frictional soil springs back from.
    #[arg(long, default_value_t = dem_core::soil_bin::DEFAULT_PRESS_FRICTION)]
    press_friction: f64,
    /// Plant Jerusalem artichokes (sandy loam): subsoil, plants at 150 mm tuber depth on the
    /// 829 × 425 mm grid, topsoil.
    #[arg(long)]
    crop: bool,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output file.
    #[arg(long, short, default_value = "out/soil_bin.txt")]
    out: PathBuf,
}

fn parse_size(s: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split('x')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--size '{s}' must look like 2.5x2.5x0.4"))?;
    if v.len() != 3 || v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        bail!("--size '{s}' needs three positive lengths, e.g. 2.5x2.5x0.4");
    }
    Ok([v[0], v[1], v[2]])
}

/// Entry point of `twin bin`.
pub fn run(a: BinArgs) -> Result<()> {
    let [l, w, d] = parse_size(&a.size)?;
    let set = MaterialSet::builtin(&a.soil)?;
    let table = set.table()?;
    let soil = table.id("soil").context("material set has no 'soil'")?;
    let target = match a.bulk_density {
        Some(rho) if !(rho.is_finite() && rho > 0.0) => {
            bail!("--bulk-density {rho} must be a positive density in kg/m³, e.g. 1536")
        }
        Some(rho) => Some(rho),
        None => (set.name == "sandy-loam").then_some(1536.0),
    };
    let mut spec = SoilBinSpec {
        length: l,
        width: w,
        layers: vec![Layer {
            material: soil,
            thickness: d,
        }],
        base_radius: a.base_radius,
        target_bulk_density: target,
        compaction: dem_core::soil_bin::Compaction::LowFriction {
            friction: a.press_friction,
        },
        seed: a.seed,
        ..SoilBinSpec::default()
    };
    if a.crop {
        let id = |n: &str| {
            table
                .id(n)
                .with_context(|| format!("material set '{}' has no '{n}' for the crop", set.name))
        };
        let tuber_depth = 0.15;
        if d <= tuber_depth + 0.05 {
            bail!("a bin with plants must be deeper than the 150 mm tuber depth plus 50 mm (got {d} m)");
        }
        spec.layers = vec![
            Layer {
                material: soil,
                thickness: d - tuber_depth,
            },
            Layer {
                material: soil,
                thickness: tuber_depth,
            },
        ];
        spec.crop = Some(CropLayer {
            after_layer: 0,
            plant: PlantSpec::default(),
            spacing: [0.829, 0.425],
            tuber_depth,
            materials: CropMaterials {
                tuber: id("tuber")?,
                root: id("root")?,
                stem: id("stem")?,
            },
            bond: set
                .bonds
                .context("material set has no bond parameters for the crop")?,
            seed: a.seed,
        });
    }
    let t0 = std::time::Instant::now();
    let bin = spec
        .generate(set.contact, &table)
        .with_context(|| format!("generating the {} bin", a.soil))?;
    if let Some(dir) = a.out.parent() {
        std::fs::create_dir_all(dir).ok();
    }
    std::fs::write(&a.out, bin.to_text())
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{} bin {l} x {w} x {d} m: {} particles ({} bonds), surface {:.3} m, bulk density {:.0} kg/m³ ({}), generated in {:.0} s -> {}",
        a.soil,
        bin.particles.len(),
        bin.bonds.len(),
        bin.surface,
        bin.bulk_density,
        target.map_or("as settled, no target".to_string(), |t| format!(
            "target {t:.0}, {:+.1} %",
            100.0 * (bin.bulk_density / t - 1.0)
        )),
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}
