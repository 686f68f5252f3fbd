//! Cost of the one-pass and the two-pass step on the case-A bed replicated 1, 2, 4 and 8
//! times, interleaved in one process (diagnostic; how `SWEEP_MIN_PER_THREAD` was chosen).
//!
//! `cargo run --release -p dem_core --example step_paths -- [THREADS] [ROUNDS]`
use dem_core::{bench_case, contact::RollingModel, input::parse_xyzr};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let threads: usize = args.next().map_or(2, |a| a.parse().expect("THREADS"));
    let rounds: usize = args.next().map_or(10, |a| a.parse().expect("ROUNDS"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let bed = parse_xyzr(include_str!("../../data/bench/bed_settled.xyzr"), 0).expect("bed");
    let reps = [1usize, 2, 4, 8];
    pool.install(|| {
        let mut sims = Vec::new();
        for &ny in &reps {
            for one_pass in [false, true] {
                let (p, d) = bench_case::replicate(&bed, 1, ny);
                let mut sim =
                    bench_case::case_a(p, d, RollingModel::from_name("epsd2").expect("epsd2"))
                        .expect("case A");
                sim.set_one_pass(Some(one_pass));
                sim.run(20).expect("warm-up");
                sims.push((ny, one_pass, sim, Vec::new()));
            }
        }
        // Every turn simulates 19.2 million particle-steps (about 2 s), whatever the bed's size.
        for round in 0..rounds {
            let n = sims.len();
            for k in 0..n {
                let (ny, _, sim, ns) = &mut sims[(k + round) % n];
                let steps = 120 * 8 / *ny as u64;
                let t0 = Instant::now();
                sim.run(steps).expect("run");
                ns.push(
                    t0.elapsed().as_secs_f64() * 1e9 / (sim.particles.len() as f64 * steps as f64),
                );
            }
        }
        for (_, one_pass, sim, ns) in &mut sims {
            ns.sort_by(f64::total_cmp);
            println!(
                "{:6} particles {}: median {:.1} ns, min {:.1} ns per particle-step",
                sim.particles.len(),
                if *one_pass { "one-pass" } else { "two-pass" },
                ns[ns.len() / 2],
                ns[0]
            );
        }
    });
}
