//! Quick look at a digging strip: tile generation, particle count, step, real-time factor,
//! mean draught (`CROP=1`: with plants). `cargo run --release -p dem_core --example digging_probe -- twin clay 10 2 4`
use dem_core::digging::FreshSoil;
use dem_core::plant::{Plant, PlantConfig, Preset, Setpoints};
use dem_core::shovel::ShovelSpec;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let preset = Preset::from_name(a.get(1).map_or("twin", |s| s)).unwrap();
    let soil = a.get(2).map_or("clay", |s| s).to_string();
    let f: f64 = a.get(3).map_or(10.0, |s| s.parse().unwrap());
    let v: f64 = a.get(4).map_or(2.0, |s| s.parse().unwrap());
    let dur: f64 = a.get(5).map_or(4.0, |s| s.parse().unwrap());
    let shovel = if a.get(6).map(|s| s.as_str()) == Some("s") {
        ShovelSpec::s_shaped()
    } else {
        ShovelSpec::fork()
    };
    let mut spec = preset.digging_spec(&soil, shovel);
    if let Ok(z) = std::env::var("DAMPING") {
        spec.hysteretic_damping = Some(z.parse().unwrap());
    }
    if std::env::var("CROP").is_ok() {
        spec.crop = Some(preset.crop());
    }
    if let Ok(a) = std::env::var("AMPLITUDE") {
        spec.set_edge_amplitude(a.parse().unwrap()).unwrap();
    }
    let t0 = std::time::Instant::now();
    let tile = FreshSoil::generate(&spec).unwrap();
    println!(
        "tile: {} particles, bulk {:.0}, floor {:.3}, {:.1} s",
        tile.particles.len(),
        tile.bulk_density,
        tile.floor_z,
        t0.elapsed().as_secs_f64()
    );
    let cfg = PlantConfig {
        digging: spec,
        plc: Default::default(),
        effects: Default::default(),
        initial: Setpoints {
            frequency_hz: f,
            speed_kmh: v,
        },
    };
    let mut p = Plant::new(cfg, tile).unwrap();
    println!(
        "plant: {} particles, dt {:.3e}",
        p.strip().simulation().particles.len(),
        p.dt()
    );
    let t1 = std::time::Instant::now();
    let mut sum = 0.0;
    let mut n = 0;
    let mut k = 0;
    let mut fast_seen = 0;
    while p.time() < dur {
        let stepped = p.step().unwrap();
        if std::env::var("FAST").is_ok() && fast_seen < 8 {
            let sim = p.strip().simulation();
            let q = &sim.particles;
            if let Some(i) = (0..q.len()).find(|&i| q.vel[i].norm() > 3.0) {
                fast_seen += 1;
                println!(
                    "fast: t {:.4} id {} v {:.2?} at x-edge {:.3} y {:.3} z {:.3} r {:.4} exch {:?}",
                    p.time(),
                    q.id[i],
                    q.vel[i].as_slice(),
                    q.pos[i].x - p.strip().edge_x(),
                    q.pos[i].y,
                    q.pos[i].z,
                    q.radius[i],
                    p.strip().exchanges()
                );
            }
        }
        if let Some(s) = stepped {
            k += 1;
            if p.time() > 1.0 {
                sum += p.hitch_force();
                n += 1;
            }
            if k % 5 == 0 {
                let l = p.tool_load();
                println!(
                    "t {:.2} plc {:.0} N, F {:.0} {:.0}, n {} exch {:?} transl {:.1} kg/s (crop {:.2}, {} plants) wall {:.0} s",
                    s.time_s,
                    s.draught_n,
                    l.draught_n,
                    l.vertical_n,
                    p.strip().simulation().particles.len(),
                    p.strip().exchanges(),
                    p.strip().translocation_rate(),
                    p.strip().crop_translocation_rate(),
                    p.strip().plants_placed(),
                    t1.elapsed().as_secs_f64()
                );
            }
        }
    }
    let sim = p.strip().simulation();
    let edge = p.strip().edge_x();
    let mut bins = vec![(0usize, f64::MIN, 0.0f64); 20];
    for i in 0..sim.particles.len() {
        let x = sim.particles.pos[i].x - edge;
        let b = ((x + 1.5) / 0.1).floor();
        if b >= 0.0 && (b as usize) < 20 {
            let e = &mut bins[b as usize];
            e.0 += 1;
            e.1 = e.1.max(sim.particles.pos[i].z);
            e.2 += sim.particles.pos[i].z;
        }
    }
    for (k, e) in bins.iter().enumerate() {
        if e.0 > 0 {
            println!(
                "x {:+.2}: n {} zmax {:.3} zmean {:.3}",
                -1.5 + 0.1 * k as f64,
                e.0,
                e.1,
                e.2 / e.0 as f64
            );
        }
    }
    let fast = (0..sim.particles.len())
        .max_by(|&a, &b| {
            sim.particles.vel[a]
                .norm()
                .total_cmp(&sim.particles.vel[b].norm())
        })
        .unwrap_or(0);
    println!(
        "fastest: {:.2} m/s at {:?} (edge {:.3}), radius {:.4}, material {}",
        sim.particles.vel[fast].norm(),
        sim.particles.pos[fast],
        edge,
        sim.particles.radius[fast],
        sim.particles.material[fast]
    );
    let w = t1.elapsed().as_secs_f64();
    let st = sim.stats();
    let np = sim.particles.len() as f64;
    println!(
        "stats: {} particles, {:.2} pair candidates and {:.2} contacts per particle, {} wall contacts, {} rebuilds in {} steps, {} bonds",
        sim.particles.len(),
        st.pair_candidates as f64 / np,
        st.pair_contacts as f64 / np,
        st.wall_contacts,
        st.rebuilds,
        sim.steps(),
        sim.bond_counts().0,
    );
    println!(
        "sim {:.2} s in {:.1} s wall: RTF {:.2}; mean hitch (PLC-cycle samples, t>1) {:.0} N",
        p.time(),
        w,
        p.time() / w,
        sum / n.max(1) as f64
    );
}
