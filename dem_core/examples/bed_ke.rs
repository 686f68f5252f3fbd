//! Prints the kinetic energy of the settled benchmark bed over time (diagnostic).
use dem_core::{bench_case, contact::RollingModel, input::parse_xyzr};
fn main() {
    let bed = parse_xyzr(include_str!("../../data/bench/bed_settled.xyzr"), 0).unwrap();
    let name = std::env::args().nth(1).unwrap_or_else(|| "epsd2".into());
    let mut sim = bench_case::case_a(
        bed,
        bench_case::DOMAIN,
        RollingModel::from_name(&name).unwrap(),
    )
    .unwrap();
    let m = sim.particles.mass[0];
    for k in 0..=20 {
        let e = sim.energy();
        let n = sim.particles.len() as f64;
        let vmax = sim
            .particles
            .vel
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        println!("step {:5} KE {:.3e} J rot {:.3e} rms {:.3e} m/s vmax {:.3e} elastic {:.4e} grav {:.6e} contacts {} wall {}", k * 250, e.translational, e.rotational, (2.0 * e.translational / (n * m)).sqrt(), vmax, e.elastic, e.gravitational, sim.stats().pair_contacts, sim.stats().wall_contacts);
        sim.run(250).unwrap();
    }
}
