//! Writes the benchmark bed without the particles case B deletes around the blade
//! (`data/bench/bed_settled_cleared.xyzr`, used by `scenes/blade_in_bed.toml`).
use dem_core::{bench_case, input::parse_xyzr, mesh::TriMesh};
use std::io::Write;
fn main() {
    let bed = parse_xyzr(include_str!("../../data/bench/bed_settled.xyzr"), 0).unwrap();
    let blade = TriMesh::read_stl(&mut std::io::Cursor::new(include_bytes!(
        "../../data/bench/blade.stl"
    )))
    .unwrap();
    let clear = bench_case::blade_clearance(&bed, &blade);
    let mut out = std::io::BufWriter::new(
        std::fs::File::create("data/bench/bed_settled_cleared.xyzr").unwrap(),
    );
    writeln!(out, "# bed_settled.xyzr less the {} particles within 6 mm of the blade plate (bench-case.md, case B). Columns: id x y z radius.", clear.iter().filter(|c| **c).count()).unwrap();
    for (p, c) in bed.iter().zip(clear) {
        if !c {
            writeln!(
                out,
                "{} {} {} {} {}",
                p.id, p.pos.x, p.pos.y, p.pos.z, p.radius
            )
            .unwrap();
        }
    }
}
