//! Where a twin-preset plant's step time goes: neighbour rebuilds, wall rebuilds, pair
//! candidates and contacts per particle, over a steady window after a warm-up.
//! `cargo run --release -p dem_core --example rtf_probe -- [THREADS] [SOIL] [WARMUP_S] [WINDOW_S] [STIFFNESS_SCALE]`
//! (the last softens the contacts, `DiggingSpec::stiffness_scale`, with the cohesion scaled alike)
use dem_core::digging::FreshSoil;
use dem_core::plant::{Plant, PlantConfig, Preset, Setpoints};
use dem_core::shovel::ShovelSpec;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let threads: usize = a.get(1).map_or(2, |s| s.parse().expect("THREADS"));
    let soil = a.get(2).map_or("clay", |s| s).to_string();
    let warm: f64 = a.get(3).map_or(2.0, |s| s.parse().expect("WARMUP_S"));
    let window: f64 = a.get(4).map_or(2.0, |s| s.parse().expect("WINDOW_S"));
    let stiffness: f64 = a
        .get(5)
        .map_or(1.0, |s| s.parse().expect("STIFFNESS_SCALE"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut spec = Preset::Twin.digging_spec(&soil, ShovelSpec::fork());
        spec.stiffness_scale = stiffness;
        spec.cohesion_scale *= stiffness;
        let mesh = ShovelSpec::fork().build().expect("mesh").mesh;
        println!("fork mesh: {} triangles", mesh.triangles().len());
        let tile = FreshSoil::generate(&spec).expect("tile");
        let cfg = PlantConfig {
            digging: spec,
            plc: Default::default(),
            effects: Default::default(),
            initial: Setpoints {
                frequency_hz: 9.75,
                speed_kmh: 2.0,
            },
        };
        let mut p = Plant::new(cfg, tile).expect("plant");
        while p.time() < warm {
            p.step().expect("step");
        }
        let s0 = p.strip().simulation().stats();
        let (t_sim0, n0) = (p.time(), p.strip().simulation().steps());
        let t0 = Instant::now();
        let mut np = 0usize;
        while p.time() < warm + window {
            p.step().expect("step");
            np += p.strip().simulation().particles.len();
        }
        let wall = t0.elapsed().as_secs_f64();
        let sim = p.strip().simulation();
        let s1 = sim.stats();
        let steps = sim.steps() - n0;
        let n = sim.particles.len() as f64;
        println!(
            "{soil} stiffness x{stiffness} threads {threads}: dt {:.3e} s, {steps} steps, {:.0} particles mean, RTF {:.3}, {:.1} us/step, {:.0} ns/particle-step, rebuilds every {:.1} steps, wall rebuilds every {:.1} steps, {:.2} candidates and {:.2} contacts per particle, {} wall contacts",
            sim.dt(),
            np as f64 / steps as f64,
            (p.time() - t_sim0) / wall,
            1e6 * wall / steps as f64,
            1e9 * wall / np as f64,
            steps as f64 / (s1.rebuilds - s0.rebuilds).max(1) as f64,
            steps as f64 / (s1.wall_rebuilds - s0.wall_rebuilds).max(1) as f64,
            s1.pair_candidates as f64 / n,
            s1.pair_contacts as f64 / n,
            s1.wall_contacts,
        );
    });
}
