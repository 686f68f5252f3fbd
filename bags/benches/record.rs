//! Recording throughput: small `PlcStatus` messages with zstd chunks on one core, against the
//! issue's 500,000 msg/s target. `cargo bench -p bags --bench record [-- MESSAGES]`.

fn main() {
    let messages = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<u64>().ok())
        .unwrap_or(2_000_000);
    let scratch = std::env::temp_dir().join(format!("bags-bench-{}", std::process::id()));
    match bags::bench::run(&scratch, messages) {
        Ok(cases) => print!("{}", bags::bench::format(&cases)),
        Err(e) => {
            eprintln!("benchmark failed: {e}");
            std::process::exit(1);
        }
    }
}
