//! Diagnostic: displacement distribution of the settled bed after 5000 steps.
use dem_core::{bench_case, contact::RollingModel, input::parse_xyzr};
fn main() {
    let bed = parse_xyzr(include_str!("../../data/bench/bed_settled.xyzr"), 0).unwrap();
    let name = std::env::args().nth(1).unwrap_or_else(|| "epsd2".into());
    let start = bed.clone();
    let mut sim = bench_case::case_a(
        bed,
        bench_case::DOMAIN,
        RollingModel::from_name(&name).unwrap(),
    )
    .unwrap();
    sim.run(5000).unwrap();
    let p = &sim.particles;
    let mut d: Vec<(f64, f64)> = start
        .iter()
        .map(|s| {
            let k = p.index_of(s.id).unwrap();
            let mut v = p.pos[k] - s.pos;
            v.y -= (v.y / 0.2).round() * 0.2;
            (v.norm(), s.pos.z)
        })
        .collect();
    d.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    let n = d.len();
    for q in [0.5, 0.9, 0.99, 0.999, 1.0] {
        let k = ((n as f64 * q) as usize).min(n - 1);
        println!("q{q}: {:.3e} m", d[k].0);
    }
    println!(
        "moved > 0.42 mm: {} particles; their start z: {:?}",
        d.iter().filter(|x| x.0 > 0.42e-3).count(),
        d.iter()
            .rev()
            .take(8)
            .map(|x| (x.1 * 1000.0).round())
            .collect::<Vec<_>>()
    );
    let e = sim.energy();
    println!("KE {:.3e} {:.3e}", e.translational, e.rotational);
}
