//! `twin bag info|recover`, `twin field import` and `twin compare`: the offline bag tools of
//! the `bags` crate on the command line.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};

use bags::compare::{compare, load_dataset, write_report, LoadOptions};
use bags::field::{import_csv, ImportOptions};
use bags::{Bag, RecoverOptions};

/// Prints to stdout; a closed pipe (`twin bag info BAG | head`) ends quietly instead of
/// panicking as `print!` would.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// Output format of the bag tools.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Human-readable text.
    Text,
    /// JSON on stdout.
    Json,
}

/// `twin bag ...`.
#[derive(Args, Debug)]
pub struct BagArgs {
    #[command(subcommand)]
    command: BagCommand,
}

#[derive(Subcommand, Debug)]
enum BagCommand {
    /// Topics, types, counts, QoS, duration and time range of a bag directory or .mcap file.
    Info {
        /// Bag directory or .mcap file.
        bag: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value = "text")]
        format: Format,
    },
    /// Rebuild a readable bag from a truncated, killed or damaged recording.
    Recover {
        /// The damaged bag directory or .mcap file.
        input: PathBuf,
        /// New bag directory to write (must not exist or be empty).
        output: PathBuf,
        /// Also keep messages of chunks that fail their CRC check (some may be damaged).
        #[arg(long)]
        keep_unverified: bool,
    },
    /// Recording throughput benchmark (small PlcStatus messages, zstd, one core).
    #[command(hide = true)]
    Bench {
        /// Messages per case.
        #[arg(long, default_value_t = 2_000_000)]
        messages: u64,
        /// Output format.
        #[arg(long, value_enum, default_value = "text")]
        format: Format,
    },
}

/// `twin field ...`.
#[derive(Args, Debug)]
pub struct FieldArgs {
    #[command(subcommand)]
    command: FieldCommand,
}

#[derive(Subcommand, Debug)]
enum FieldCommand {
    /// Turn a field CSV (steady operating points, or a time series with `time_s`) into a bag.
    Import {
        /// The CSV file (`#` comment lines allowed).
        csv: PathBuf,
        /// New bag directory.
        out_dir: PathBuf,
        /// Soil name stored in each observation, e.g. `clay`.
        #[arg(long, default_value = "")]
        soil: String,
        /// Working depth of the shovel, m.
        #[arg(long)]
        depth: Option<f64>,
        /// Source name stored in each observation (default: the CSV file name).
        #[arg(long)]
        source: Option<String>,
        /// Stamp of steady observations / offset of time-series stamps, s.
        #[arg(long, default_value_t = 0.0)]
        start: f64,
    },
}

/// `twin compare FIELD SIM`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Field data: bag (FieldObservation or PlcStatus) or CSV.
    field: PathBuf,
    /// Twin data: bag (FieldObservation or PlcStatus) or CSV.
    sim: PathBuf,
    /// Directory for report.md, comparison.json and the SVG plots.
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
    /// Output format on stdout.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
    /// Read the twin's draught from this CSV column (e.g. `reference_dem_n`).
    #[arg(long)]
    sim_draught_column: Option<String>,
    /// Only this topic of the field bag.
    #[arg(long)]
    field_topic: Option<String>,
    /// Only this topic of the twin bag.
    #[arg(long)]
    sim_topic: Option<String>,
    /// Leading fraction of each constant-setpoint segment of a time series dropped as transient.
    #[arg(long, default_value_t = 0.25)]
    settle_fraction: f64,
}

/// Runs `twin bag ...`.
pub fn run_bag(a: BagArgs) -> Result<()> {
    match a.command {
        BagCommand::Info { bag, format } => {
            let b = Bag::open(&bag)?;
            match format {
                Format::Text => emit(&b.info().to_string())?,
                Format::Json => emit(&(serde_json::to_string_pretty(b.info())? + "\n"))?,
            }
            Ok(())
        }
        BagCommand::Recover {
            input,
            output,
            keep_unverified,
        } => {
            let opts = RecoverOptions {
                keep_unverified,
                ..RecoverOptions::default()
            };
            let report = bags::recover(&input, &output, opts)
                .with_context(|| format!("recovering {}", input.display()))?;
            emit(&report.to_string())?;
            Ok(())
        }
        BagCommand::Bench { messages, format } => {
            let scratch =
                std::env::temp_dir().join(format!("twin-bag-bench-{}", std::process::id()));
            let cases = bags::bench::run(&scratch, messages)?;
            match format {
                Format::Text => emit(&bags::bench::format(&cases))?,
                Format::Json => emit(&(serde_json::to_string_pretty(&cases)? + "\n"))?,
            }
            Ok(())
        }
    }
}

/// Runs `twin field ...`.
pub fn run_field(a: FieldArgs) -> Result<()> {
    match a.command {
        FieldCommand::Import {
            csv,
            out_dir,
            soil,
            depth,
            source,
            start,
        } => {
            anyhow::ensure!(
                start.is_finite() && start >= 0.0,
                "--start must be a time >= 0 s, got {start}"
            );
            let opts = ImportOptions {
                soil,
                depth_m: depth.unwrap_or(f64::NAN),
                source,
                start_ns: (start * 1e9).round() as u64,
            };
            let r = import_csv(&csv, &out_dir, &opts)?;
            println!(
                "wrote {} messages on {} to {}",
                r.messages,
                r.topic,
                r.bag.dir.display()
            );
            if !r.ignored_columns.is_empty() {
                println!(
                    "columns not stored (no field in the message): {}",
                    r.ignored_columns.join(", ")
                );
            }
            Ok(())
        }
    }
}

/// Runs `twin compare`.
pub fn run_compare(a: CompareArgs) -> Result<()> {
    let base = LoadOptions {
        settle_fraction: a.settle_fraction,
        ..LoadOptions::default()
    };
    let field = load_dataset(
        &a.field,
        &LoadOptions {
            topic: a.field_topic.clone(),
            ..base.clone()
        },
    )
    .with_context(|| format!("loading field data {}", a.field.display()))?;
    let twin = load_dataset(
        &a.sim,
        &LoadOptions {
            topic: a.sim_topic.clone(),
            draught_column: a.sim_draught_column.clone(),
            ..base
        },
    )
    .with_context(|| format!("loading twin data {}", a.sim.display()))?;
    let cmp = compare(&field, &twin)?;
    let files = write_report(&cmp, &field, &twin, &a.out)?;
    match a.format {
        Format::Json => emit(&(serde_json::to_string_pretty(&cmp)? + "\n"))?,
        Format::Text => {
            use std::fmt::Write as _;
            let mut o = String::new();
            writeln!(
                o,
                "{:>8} {:>8} {:>12} {:>12} {:>8} {:>10} {:>10} {:>8}",
                "f (Hz)",
                "v (km/h)",
                "field F (N)",
                "twin F (N)",
                "err",
                "field P",
                "twin P",
                "err"
            )?;
            let pct = |e: Option<f64>| e.map_or("-".to_string(), |e| format!("{:+.1}%", 100.0 * e));
            for p in &cmp.points {
                writeln!(
                    o,
                    "{:>8} {:>8} {:>12.1} {:>12.1} {:>8} {:>10.3} {:>10.3} {:>8}",
                    p.frequency_hz,
                    p.speed_kmh,
                    p.field_draught_n,
                    p.twin_draught_n,
                    pct(p.draught_rel_error),
                    p.field_drawbar_kw,
                    p.twin_drawbar_kw,
                    pct(p.drawbar_rel_error)
                )?;
            }
            let m = |e: Option<f64>| e.map_or("-".to_string(), |e| format!("{:.2}%", 100.0 * e));
            writeln!(
                o,
                "mean relative error: draught {}, drawbar power {} ({} points)",
                m(cmp.draught_mean_rel_error),
                m(cmp.drawbar_mean_rel_error),
                cmp.points.len()
            )?;
            if !cmp.unmatched_field.is_empty() || !cmp.unmatched_twin.is_empty() {
                writeln!(
                    o,
                    "unmatched (Hz, km/h): field {:?}, twin {:?}",
                    cmp.unmatched_field, cmp.unmatched_twin
                )?;
            }
            writeln!(o, "report: {}", files[0].display())?;
            emit(&o)?;
        }
    }
    Ok(())
}
