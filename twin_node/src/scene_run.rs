//! `twin sim`: run a scene file offline with a progress bar, writing wall forces (CSV),
//! particle snapshots (VTU + a ParaView `.pvd` time series) and a summary (JSON).

use anyhow::{bail, Context, Result};
use clap::Args;
use dem_core::export::write_vtu;
use dem_core::scene::Scene;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The built-in scene: the vibrating blade of `bench-case.md` in the settled bed.
const BUILTIN_SCENE: &str = include_str!("../../scenes/blade_in_bed.toml");
const BUILTIN_ASSETS: &[(&str, &[u8])] = &[
    (
        "../data/bench/bed_settled_cleared.xyzr",
        include_bytes!("../../data/bench/bed_settled_cleared.xyzr"),
    ),
    (
        "../data/bench/blade.stl",
        include_bytes!("../../data/bench/blade.stl"),
    ),
];

/// Options of `twin sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    /// Scene file (TOML). Without it the built-in blade-in-bed scene runs.
    scene: Option<PathBuf>,
    /// Output directory (default `out/<scene name>`).
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Override the scene's duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar (for logs and CI).
    #[arg(long)]
    quiet: bool,
}

#[derive(Serialize)]
struct Summary {
    scene: String,
    particles: usize,
    steps: u64,
    dt_s: f64,
    rayleigh_time_s: f64,
    simulated_s: f64,
    wall_clock_s: f64,
    real_time_factor: f64,
    particle_steps_per_s: f64,
    rebuilds: u64,
    warnings: Vec<String>,
    mean_wall_force_n: Vec<(String, [f64; 3])>,
}

/// Entry point of `twin sim`.
pub fn run(a: SimArgs) -> Result<()> {
    let (text, name, base) = match &a.scene {
        Some(p) => (
            std::fs::read_to_string(p)
                .with_context(|| format!("reading scene file {}", p.display()))?,
            p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".into()),
            Some(p.parent().map(Path::to_path_buf).unwrap_or_default()),
        ),
        None => (BUILTIN_SCENE.to_string(), "blade_in_bed".to_string(), None),
    };
    let mut scene = Scene::from_toml(&text).with_context(|| format!("in scene '{name}'"))?;
    if let Some(d) = a.duration {
        scene.simulation.duration = d;
    }
    let loader = |path: &str| -> Result<Vec<u8>, String> {
        match &base {
            Some(dir) => std::fs::read(dir.join(path))
                .map_err(|e| format!("{e} (paths are relative to the scene file)")),
            None => BUILTIN_ASSETS
                .iter()
                .find(|(p, _)| *p == path)
                .map(|(_, b)| b.to_vec())
                .ok_or_else(|| "not a built-in asset".to_string()),
        }
    };
    let out_dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&name));
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = a.threads {
        if t == 0 {
            bail!("--threads must be at least 1");
        }
        builder = builder.num_threads(t);
    }
    let pool = builder.build()?;
    pool.install(|| simulate(&scene, &loader, &name, &out_dir, a.quiet))
}

fn simulate(
    scene: &Scene,
    loader: &dyn Fn(&str) -> Result<Vec<u8>, String>,
    name: &str,
    out_dir: &Path,
    quiet: bool,
) -> Result<()> {
    let mut sim = scene
        .build(loader)
        .with_context(|| format!("building scene '{name}'"))?;
    let steps = (scene.simulation.duration / sim.dt()).round().max(1.0) as u64;
    tracing::info!(
        particles = sim.particles.len(),
        dt = sim.dt(),
        steps,
        "scene '{name}': {} particles, dt = {:.3e} s ({:.1} % of the Rayleigh time), {steps} steps",
        sim.particles.len(),
        sim.dt(),
        100.0 * sim.dt() / sim.rayleigh_time()
    );
    let every = scene.output.wall_forces_every;
    let mut csv = csv::Writer::from_path(out_dir.join("wall_forces.csv"))?;
    csv.write_record([
        "time_s", "wall", "fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm", "contacts",
    ])?;
    let nw = sim.walls().len();
    let mut acc = vec![[0.0f64; 7]; nw];
    let mut total = vec![[0.0f64; 3]; nw];
    let snap_every = scene.output.snapshot_every;
    let mut snapshots: Vec<(f64, String)> = Vec::new();
    let mut next_snap = 0.0;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(steps)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps, {msg}, eta {eta}")
            .expect("static template"),
    );
    let t0 = Instant::now();
    for s in 1..=steps {
        if snap_every > 0.0 && sim.time() + 1e-12 >= next_snap {
            snapshots.push(write_snapshot(&sim, out_dir, snapshots.len())?);
            next_snap += snap_every;
        }
        sim.step()
            .with_context(|| format!("step {s} at t = {:.6} s", sim.time()))?;
        for (k, a) in acc.iter_mut().enumerate() {
            let l = sim.wall_load(k);
            let v = [
                l.force.x,
                l.force.y,
                l.force.z,
                l.torque.x,
                l.torque.y,
                l.torque.z,
                l.contacts as f64,
            ];
            for c in 0..7 {
                a[c] += v[c];
            }
            for c in 0..3 {
                total[k][c] += v[c] / steps as f64;
            }
        }
        if every > 0 && s % every == 0 {
            for (k, a) in acc.iter_mut().enumerate() {
                let mut row = vec![format!("{:.6e}", sim.time()), sim.walls()[k].name.clone()];
                row.extend(a.iter().map(|x| format!("{:.6e}", x / every as f64)));
                csv.write_record(&row)?;
                *a = [0.0; 7];
            }
        }
        if s % 100 == 0 {
            let rtf = sim.time() / t0.elapsed().as_secs_f64();
            bar.set_position(s);
            bar.set_message(format!(
                "t = {:.3} s, real-time factor {rtf:.3}",
                sim.time()
            ));
        }
    }
    bar.finish_and_clear();
    csv.flush()?;
    snapshots.push(write_snapshot(&sim, out_dir, snapshots.len())?);
    let mut pvd = BufWriter::new(std::fs::File::create(out_dir.join("particles.pvd"))?);
    writeln!(
        pvd,
        r#"<?xml version="1.0"?><VTKFile type="Collection" version="0.1"><Collection>"#
    )?;
    for (t, f) in &snapshots {
        writeln!(pvd, r#"<DataSet timestep="{t}" file="{f}"/>"#)?;
    }
    writeln!(pvd, "</Collection></VTKFile>")?;
    pvd.flush()?;
    let wall = t0.elapsed().as_secs_f64();
    let summary = Summary {
        scene: name.to_string(),
        particles: sim.particles.len(),
        steps,
        dt_s: sim.dt(),
        rayleigh_time_s: sim.rayleigh_time(),
        simulated_s: sim.time(),
        wall_clock_s: wall,
        real_time_factor: sim.time() / wall,
        particle_steps_per_s: sim.particles.len() as f64 * steps as f64 / wall,
        rebuilds: sim.stats().rebuilds,
        warnings: sim.warnings().to_vec(),
        mean_wall_force_n: sim
            .walls()
            .iter()
            .zip(&total)
            .map(|(w, f)| (w.name.clone(), *f))
            .collect(),
    };
    std::fs::write(
        out_dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    println!(
        "{name}: {} particles, {steps} steps of {:.3e} s in {wall:.1} s (real-time factor {:.4}, {:.3e} particle-steps/s)",
        summary.particles, summary.dt_s, summary.real_time_factor, summary.particle_steps_per_s
    );
    for (w, f) in &summary.mean_wall_force_n {
        println!(
            "  mean force on {w}: [{:.3}, {:.3}, {:.3}] N",
            f[0], f[1], f[2]
        );
    }
    println!(
        "outputs in {}: wall_forces.csv, particles.pvd ({} VTU snapshots), summary.json",
        out_dir.display(),
        snapshots.len()
    );
    Ok(())
}

fn write_snapshot(
    sim: &dem_core::simulation::Simulation,
    dir: &Path,
    k: usize,
) -> Result<(f64, String)> {
    let file = format!("particles_{k:04}.vtu");
    let mut w = BufWriter::new(std::fs::File::create(dir.join(&file))?);
    write_vtu(&sim.particles, sim.time(), &mut w)?;
    w.flush()?;
    Ok((sim.time(), file))
}
