//! `twin bench`: the throughput, memory and physics figures of `bench-case.md`.
//!
//! Each (case, rolling model, thread count) runs in a child process of this same binary, so
//! peak memory is measured per configuration and a thread pool of exactly that size is used.
//! Results are bit-identical for any thread count (see `dem_core::simulation`), so case B's
//! force statistics are computed once, in the run with the most threads, and reported on every
//! case-B line.

use crate::stats::median;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use dem_core::bench_case;
use dem_core::contact::RollingModel;
use dem_core::input::parse_xyzr;
use dem_core::mesh::TriMesh;
use dem_core::simulation::SimdLimit;
use serde::{Deserialize, Serialize};
use std::io::Cursor;
use std::time::Instant;

/// The settled bed of the benchmark (shipped in the binary so `twin bench` runs anywhere).
const BED: &str = include_str!("../../data/bench/bed_settled.xyzr");
/// The blade mesh of case B.
const BLADE: &[u8] = include_bytes!("../../data/bench/blade.stl");

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq, Serialize, Deserialize)]
enum Case {
    A,
    B,
}

/// Which step the engine takes between the first and last step of a run.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum StepPath {
    /// By size, as every other command runs (`Simulation::set_one_pass(None)`).
    Auto,
    /// The one-pass step (force, kick and drift per block of particles) at every size.
    OnePass,
    /// The two-pass step (all forces, then all kicks and drifts) at every size.
    TwoPass,
}

impl StepPath {
    fn one_pass(self) -> Option<bool> {
        match self {
            StepPath::Auto => None,
            StepPath::OnePass => Some(true),
            StepPath::TwoPass => Some(false),
        }
    }
}

/// The widest SIMD path the pair loop may take (all give the same bits).
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum SimdPath {
    /// The widest the CPU has (the default of every command).
    Best,
    /// At most four lanes with AVX2 (no AVX-512 registers).
    Avx2,
    /// Two lanes in SSE2 registers.
    Sse2,
}

impl SimdPath {
    fn limit(self) -> SimdLimit {
        match self {
            SimdPath::Best => SimdLimit::Best,
            SimdPath::Avx2 => SimdLimit::Avx2,
            SimdPath::Sse2 => SimdLimit::Sse2,
        }
    }
}

/// A value's name on the command line (for the worker processes' arguments).
fn arg_name(v: impl ValueEnum) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_owned())
        .unwrap_or_default()
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum Format {
    Text,
    Json,
}

/// Options of `twin bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Cases to run (default: both).
    #[arg(long, value_delimiter = ',', default_values = ["a", "b"])]
    case: Vec<Case>,
    /// Rolling models to run: epsd2, cdt (default: both).
    #[arg(long, value_delimiter = ',', default_values = ["epsd2", "cdt"])]
    rolling: Vec<String>,
    /// Thread counts to run.
    #[arg(long, value_delimiter = ',', default_values = ["1", "2"])]
    threads: Vec<usize>,
    /// Timed steps per run.
    #[arg(long, default_value_t = 5000)]
    steps: u64,
    /// Steps of the case-B physics run (0.4 s at 3.2e-5 s); means over t = 0.2–0.4 s.
    #[arg(long, default_value_t = 12_500)]
    physics_steps: u64,
    /// Realisations of the case-B physics run, averaged: realisation k > 0 starts from the
    /// bed with every particle moved by a seeded displacement of at most 10 µm per axis
    /// (0.2 % of a radius, a few settled overlaps: another initial state of the same bed;
    /// 0.1 µm left the trajectories correlated over the 0.4 s).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
    physics_seeds: u64,
    /// Also measure cost per particle-step from 20,000 to 160,000 particles (replicated bed).
    #[arg(long)]
    scaling: bool,
    /// Engine step for every run: auto (by size, the default of every command), one-pass or
    /// two-pass (same results; for comparing their cost).
    #[arg(long, value_enum, default_value_t = StepPath::Auto)]
    step: StepPath,
    /// SIMD path of the pair loop for every run: best (the widest the CPU has, the default of
    /// every command), avx2 or sse2 (same results; for comparing their cost).
    #[arg(long, value_enum, default_value_t = SimdPath::Best)]
    simd: SimdPath,
    /// Output format: one line per run (text) or one JSON object per line (json).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Internal: run one configuration in this process and print its JSON.
    #[arg(long, hide = true)]
    worker: bool,
    /// Internal: run the interleaved scaling measurement in this process and print its JSON.
    #[arg(long, hide = true)]
    scaling_worker: bool,
    /// Internal: bed replication (nx,ny) for the scaling runs.
    #[arg(long, hide = true, value_delimiter = ',', default_values = ["1", "1"])]
    replicate: Vec<usize>,
    /// Internal: realisation of the bed (0 = as settled).
    #[arg(long, hide = true, default_value_t = 0)]
    perturb: u64,
}

/// One result line.
#[derive(Debug, Serialize, Deserialize, Clone)]
struct Record {
    case: Case,
    rolling: String,
    threads: usize,
    particles: usize,
    steps: u64,
    wall_s: f64,
    particle_steps_per_s: f64,
    ns_per_particle_step: f64,
    peak_rss_bytes_per_particle: f64,
    rebuilds: u64,
    pairs_per_particle: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    mean_fx_n: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mean_fz_n: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fx_per_0_1s_window_n: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fx_by_phase_n: Option<Vec<f64>>,
    /// Case B: mean Fx and Fz of each realisation (`--physics-seeds`), N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fx_seeds_n: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fz_seeds_n: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    replicate: Option<[usize; 2]>,
    /// Scaling runs: cost per particle-step relative to the 20,000-particle bed, over all
    /// interleaved rounds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cost_vs_smallest: Option<f64>,
    /// Scaling runs: the median over rounds of the ratio within the same round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cost_vs_smallest_median: Option<f64>,
    /// Scaling runs: ns per particle-step in each interleaved round.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ns_per_particle_step_rounds: Option<Vec<f64>>,
}

fn rolling_model(name: &str) -> Result<RollingModel> {
    match RollingModel::from_name(name) {
        Some(m @ (RollingModel::ConstantTorque(_) | RollingModel::ElasticPlastic(_))) => Ok(m),
        _ => bail!("unknown rolling model '{name}': use epsd2 or cdt"),
    }
}

fn peak_rss_bytes() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map(|kb| kb * 1024.0)
        .unwrap_or(f64::NAN)
}

/// Runs one configuration in this process.
fn worker(a: &BenchArgs) -> Result<Record> {
    let case = *a.case.first().context("--case needed")?;
    let rolling_name = a.rolling.first().context("--rolling needed")?.clone();
    let rolling = rolling_model(&rolling_name)?;
    let threads = *a.threads.first().context("--threads needed")?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let mut bed = parse_xyzr(BED, 0)?;
    perturb(&mut bed, a.perturb);
    let (nx, ny) = (
        a.replicate[0].max(1),
        a.replicate.get(1).copied().unwrap_or(1).max(1),
    );
    pool.install(|| -> Result<Record> {
        let mut sim = match case {
            Case::A => {
                let (p, d) = bench_case::replicate(&bed, nx, ny);
                bench_case::case_a(p, d, rolling)?
            }
            Case::B => {
                let blade = TriMesh::read_stl(&mut Cursor::new(BLADE))?;
                bench_case::case_b(bed, blade, rolling)?
            }
        };
        sim.set_one_pass(a.step.one_pass());
        sim.set_simd_limit(a.simd.limit());
        let n = sim.particles.len();
        let physics = case == Case::B && a.physics_steps > a.steps;
        let blade = sim.wall_index("blade");
        let mut fx = Vec::new();
        let mut fz = Vec::new();
        let t0 = Instant::now();
        let total = if physics { a.physics_steps } else { a.steps };
        // The timed steps, then the rest of the physics run; only the blade load is read
        // between steps, so the engine may fuse one step's closing kick with the next one's
        // opening kick and drift (`Simulation::run_with`).
        let mut record = |v: &dem_core::simulation::StepView<'_>| {
            if let Some(b) = blade {
                let f = v.wall_load(b).force;
                fx.push(f.x);
                fz.push(f.z);
            }
        };
        sim.run_with(a.steps.min(total), &mut record)?;
        let wall_s = t0.elapsed().as_secs_f64();
        let rebuilds_timed = sim.stats().rebuilds;
        sim.run_with(total.saturating_sub(a.steps), &mut record)?;
        let st = sim.stats();
        let mut r = Record {
            case,
            rolling: rolling_name.clone(),
            threads,
            particles: n,
            steps: a.steps,
            wall_s,
            particle_steps_per_s: n as f64 * a.steps as f64 / wall_s,
            ns_per_particle_step: wall_s * 1e9 / (n as f64 * a.steps as f64),
            peak_rss_bytes_per_particle: peak_rss_bytes() / n as f64,
            rebuilds: rebuilds_timed,
            pairs_per_particle: st.pair_candidates as f64 / n as f64,
            mean_fx_n: None,
            mean_fz_n: None,
            fx_per_0_1s_window_n: None,
            fx_by_phase_n: None,
            fx_seeds_n: None,
            fz_seeds_n: None,
            replicate: (nx * ny > 1).then_some([nx, ny]),
            cost_vs_smallest: None,
            cost_vs_smallest_median: None,
            ns_per_particle_step_rounds: None,
        };
        if physics {
            let dt = sim.dt();
            let mean_in = |v: &[f64], t0: f64, t1: f64| {
                let sel: Vec<f64> = v
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| {
                        let t = (*k + 1) as f64 * dt;
                        t > t0 && t <= t1 + 1e-12
                    })
                    .map(|(_, x)| *x)
                    .collect();
                sel.iter().sum::<f64>() / sel.len().max(1) as f64
            };
            r.mean_fx_n = Some(mean_in(&fx, 0.2, 0.4));
            r.mean_fz_n = Some(mean_in(&fz, 0.2, 0.4));
            r.fx_per_0_1s_window_n = Some(
                (0..4)
                    .map(|w| mean_in(&fx, w as f64 * 0.1, (w + 1) as f64 * 0.1))
                    .collect(),
            );
            // Phase 0 = fastest forward: velocity 0.5 + 0.1π cos(2π·10 t) peaks at t = 0.
            let mut bins = [(0.0, 0usize); 10];
            for (k, x) in fx.iter().enumerate() {
                let t = (k + 1) as f64 * dt;
                if t > 0.2 {
                    let ph = (t * 10.0).fract();
                    let b = ((ph * 10.0) as usize).min(9);
                    bins[b].0 += x;
                    bins[b].1 += 1;
                }
            }
            r.fx_by_phase_n = Some(bins.iter().map(|(s, c)| s / (*c).max(1) as f64).collect());
        }
        Ok(r)
    })
}

/// Moves every particle by a displacement of at most 10 µm per axis, seeded by `seed`
/// (none for 0): another initial state of the same settled bed.
fn perturb(bed: &mut [dem_core::particles::ParticleInit], seed: u64) {
    if seed == 0 {
        return;
    }
    // SplitMix64: a fixed, well-mixed sequence per (seed, particle).
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    for (i, p) in bed.iter_mut().enumerate() {
        for a in 0..3 {
            let z = mix(seed.wrapping_mul(0x1_0000_0001) ^ (3 * i as u64 + a as u64));
            let u = (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            p.pos[a] += 1e-5 * u;
        }
    }
}

fn print(r: &Record, f: Format) -> Result<()> {
    match f {
        Format::Json => println!("{}", serde_json::to_string(r)?),
        Format::Text => {
            let mut line = format!(
                "case {:?} {:5} threads {} particles {:6} steps {:5}: {:.3e} particle-steps/s ({:.0} ns each), peak RSS {:.0} B/particle, {} rebuilds, {:.2} pairs/particle",
                r.case, r.rolling, r.threads, r.particles, r.steps, r.particle_steps_per_s,
                r.ns_per_particle_step, r.peak_rss_bytes_per_particle, r.rebuilds, r.pairs_per_particle
            );
            if let (Some(fx), Some(fz)) = (r.mean_fx_n, r.mean_fz_n) {
                line += &format!("; blade mean Fx {fx:.2} N, Fz {fz:.2} N over t = 0.2-0.4 s");
            }
            if let (Some(fx), Some(fz)) = (&r.fx_seeds_n, &r.fz_seeds_n) {
                line += &format!(
                    " (mean of {} realisations: Fx {fx:.2?}, Fz {fz:.2?})",
                    fx.len()
                );
            }
            if let Some(w) = &r.fx_per_0_1s_window_n {
                line += &format!("; Fx per 0.1 s {w:.1?}");
            }
            if let Some(p) = &r.fx_by_phase_n {
                line += &format!("; Fx by phase {p:.0?}");
            }
            println!("{line}");
        }
    }
    Ok(())
}

/// Copies of the bed along y in the scaling runs: 20,000 to 160,000 particles.
const SCALING_REPS: [usize; 4] = [1, 2, 4, 8];
/// Timed rounds of the interleaved scaling measurement.
const SCALING_ROUNDS: usize = 20;

/// Cost per particle-step (ns) of each bed of [`SCALING_REPS`] in each round, measured in
/// one process: all beds are built, then each round times every bed in turn, the order
/// rotating by round, for the same number of particle-steps (the largest bed `steps /
/// rounds` steps, a bed k times smaller k times as many), so every turn lasts about as long.
/// A shared machine's load comes and goes within seconds; turns of equal length, interleaved,
/// see it alike, so the ratio of the beds' total times is a fair one.
fn scaling_worker(a: &BenchArgs) -> Result<Vec<Vec<f64>>> {
    let rolling = rolling_model(a.rolling.first().context("--rolling needed")?)?;
    let threads = *a.threads.first().context("--threads needed")?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let bed = parse_xyzr(BED, 0)?;
    let largest = SCALING_REPS[SCALING_REPS.len() - 1];
    let turn = (a.steps / SCALING_ROUNDS as u64).max(10);
    pool.install(|| -> Result<Vec<Vec<f64>>> {
        let mut sims = Vec::new();
        for ny in SCALING_REPS {
            let (p, d) = bench_case::replicate(&bed, 1, ny);
            let mut sim = bench_case::case_a(p, d, rolling)?;
            sim.set_one_pass(a.step.one_pass());
            sim.set_simd_limit(a.simd.limit());
            // Warm-up: the first neighbour build and the first touch of every page.
            sim.run(20)?;
            let steps = turn * (largest / ny) as u64;
            sims.push((sim, steps));
        }
        let mut ns = vec![Vec::with_capacity(SCALING_ROUNDS); sims.len()];
        for round in 0..SCALING_ROUNDS {
            for k in 0..sims.len() {
                let i = (k + round) % sims.len();
                let (sim, steps) = &mut sims[i];
                let t0 = Instant::now();
                sim.run(*steps)?;
                let per = sim.particles.len() as f64 * *steps as f64;
                ns[i].push(t0.elapsed().as_secs_f64() * 1e9 / per);
            }
        }
        Ok(ns)
    })
}

/// Runs [`scaling_worker`] in a child process with a pool of `threads`: per bed, the ns per
/// particle-step of every round.
fn child_scaling(
    exe: &std::path::Path,
    rolling: &str,
    threads: usize,
    steps: u64,
    step: StepPath,
    simd: SimdPath,
) -> Result<Vec<Vec<f64>>> {
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["bench", "--scaling-worker", "--case", "a"])
        .args(["--rolling", rolling])
        .args(["--threads", &threads.to_string()])
        .args(["--steps", &steps.to_string()])
        .args(["--step", &arg_name(step)])
        .args(["--simd", &arg_name(simd)]);
    let costs: Vec<Vec<f64>> = run_worker(cmd, &format!("scaling ({rolling}, {threads} threads)"))?;
    if costs.len() != SCALING_REPS.len() {
        bail!(
            "the scaling worker returned {} costs, expected {}",
            costs.len(),
            SCALING_REPS.len()
        );
    }
    Ok(costs)
}

/// One configuration for a worker process.
#[derive(Clone, Copy)]
struct Job<'a> {
    case: Case,
    rolling: &'a str,
    threads: usize,
    steps: u64,
    physics: u64,
    rep: [usize; 2],
    perturb: u64,
    step: StepPath,
    simd: SimdPath,
}

/// Runs `job` in a fresh process (so its peak RSS is its own).
fn child(exe: &std::path::Path, job: Job) -> Result<Record> {
    let Job {
        case,
        rolling,
        threads,
        steps,
        physics,
        rep,
        perturb,
        step,
        simd,
    } = job;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["bench", "--worker"])
        .args([
            "--case",
            match case {
                Case::A => "a",
                Case::B => "b",
            },
        ])
        .args(["--rolling", rolling])
        .args(["--threads", &threads.to_string()])
        .args(["--steps", &steps.to_string()])
        .args(["--physics-steps", &physics.to_string()])
        .args(["--replicate", &format!("{},{}", rep[0], rep[1])])
        .args(["--perturb", &perturb.to_string()])
        .args(["--step", &arg_name(step)])
        .args(["--simd", &arg_name(simd)]);
    run_worker(cmd, &format!("{case:?} ({rolling}, {threads} threads)"))
}

/// Runs a worker process of this binary and reads the JSON it prints.
fn run_worker<T: serde::de::DeserializeOwned>(
    mut cmd: std::process::Command,
    what: &str,
) -> Result<T> {
    let out = cmd
        .output()
        .with_context(|| format!("starting the {what} benchmark worker"))?;
    if !out.status.success() {
        bail!(
            "the {what} benchmark worker failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    serde_json::from_slice(&out.stdout)
        .with_context(|| format!("reading the {what} benchmark worker's JSON"))
}

/// Entry point of `twin bench`.
pub fn run(a: BenchArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    if a.threads.contains(&0) {
        bail!("--threads values must be at least 1");
    }
    for r in &a.rolling {
        rolling_model(r)?;
    }
    if a.scaling_worker {
        let costs = scaling_worker(&a)?;
        println!("{}", serde_json::to_string(&costs)?);
        return Ok(());
    }
    if a.worker {
        let r = worker(&a)?;
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    let exe = std::env::current_exe()?;
    let max_threads = *a.threads.iter().max().unwrap_or(&1);
    for &case in &a.case {
        for rolling in &a.rolling {
            // Case-B physics once, with the most threads; results are thread-count independent.
            let mut physics: Option<Record> = None;
            let mut records = Vec::new();
            for &t in a.threads.iter().rev() {
                let ph = if case == Case::B && t == max_threads {
                    a.physics_steps
                } else {
                    0
                };
                let job = Job {
                    case,
                    rolling,
                    threads: t,
                    steps: a.steps,
                    physics: ph,
                    rep: [1, 1],
                    perturb: 0,
                    step: a.step,
                    simd: a.simd,
                };
                let r = child(&exe, job)?;
                if ph > 0 {
                    let mut p = r.clone();
                    if a.physics_seeds > 1 {
                        let (mut fx, mut fz) = (vec![p.mean_fx_n], vec![p.mean_fz_n]);
                        for k in 1..a.physics_seeds {
                            let q = child(&exe, Job { perturb: k, ..job })?;
                            fx.push(q.mean_fx_n);
                            fz.push(q.mean_fz_n);
                        }
                        let all = |v: Vec<Option<f64>>| v.into_iter().collect::<Option<Vec<f64>>>();
                        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
                        p.fx_seeds_n = all(fx);
                        p.fz_seeds_n = all(fz);
                        p.mean_fx_n = p.fx_seeds_n.as_deref().map(mean);
                        p.mean_fz_n = p.fz_seeds_n.as_deref().map(mean);
                    }
                    physics = Some(p);
                }
                records.push(r);
            }
            records.reverse();
            for mut r in records {
                if let Some(p) = &physics {
                    r.mean_fx_n = p.mean_fx_n;
                    r.mean_fz_n = p.mean_fz_n;
                    r.fx_per_0_1s_window_n.clone_from(&p.fx_per_0_1s_window_n);
                    r.fx_by_phase_n.clone_from(&p.fx_by_phase_n);
                    r.fx_seeds_n.clone_from(&p.fx_seeds_n);
                    r.fz_seeds_n.clone_from(&p.fz_seeds_n);
                }
                print(&r, a.format)?;
            }
        }
    }
    if a.scaling {
        let rolling = a.rolling.first().cloned().unwrap_or_else(|| "epsd2".into());
        let steps = (a.steps / 5).max(500);
        // Copies along the periodic y axis: each copy's neighbours are the same particles as
        // in the original bed, so the larger beds move as the 20,000-particle one and rebuild
        // as often. Copies along x lose the walls between them; their seams relax and rebuild
        // 3.5 times as often, which measures another motion, not the same physics at larger N.
        let reps = SCALING_REPS.map(|ny| [1, ny]);
        let rounds = child_scaling(&exe, &rolling, max_threads, steps, a.step, a.simd)?;
        // Every turn has the same particle-steps, so the mean of a bed's turns is its total.
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let base = mean(&rounds[0]);
        for (rep, ns) in reps.into_iter().zip(&rounds) {
            let job = Job {
                case: Case::A,
                rolling: &rolling,
                threads: max_threads,
                steps,
                physics: 0,
                rep,
                perturb: 0,
                step: a.step,
                simd: a.simd,
            };
            let mut r = child(&exe, job)?;
            let cost = mean(ns) / base;
            let mut same_round: Vec<f64> = ns.iter().zip(&rounds[0]).map(|(x, b)| x / b).collect();
            let med = median(&mut same_round).unwrap_or(f64::NAN);
            r.cost_vs_smallest = Some(cost);
            r.cost_vs_smallest_median = Some(med);
            r.ns_per_particle_step_rounds = Some(ns.clone());
            // Marks every scaling run, the unreplicated one too, apart from the main table.
            r.replicate = Some(rep);
            print(&r, a.format)?;
            if a.format == Format::Text {
                println!(
                    "  scaling: {} particles cost {cost:.3}x per particle-step of the 20,000-particle bed ({SCALING_ROUNDS} interleaved rounds, {:.0} ns against {base:.0}; median same-round ratio {med:.3})",
                    r.particles,
                    mean(ns),
                );
            }
        }
    }
    Ok(())
}
