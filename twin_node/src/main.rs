//! `twin`: the harvester-twin command line.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bag_cmd;
mod bench;
mod bin_cmd;
mod calibrate;
mod can;
mod field_cal;
mod gap;
mod gap_cmd;
mod logging;
mod plant_setup;
mod predict;
mod record;
mod replay;
mod ros;
mod run_cmd;
mod runtime;
mod scene_run;
mod stats;

/// The harvester-twin digital twin of a vibrating root-tuber digging shovel.
#[derive(Parser, Debug)]
#[command(name = "twin", version, about)]
struct Cli {
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info` or `dem_core=debug`.
    #[arg(
        long,
        global = true,
        default_value = logging::DEFAULT_FILTER,
        env = "TWIN_LOG"
    )]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the digital twin live (default: clay, fork shovel, 200 mm, 9.75 Hz, 2 km/h, twin preset).
    Run(run_cmd::RunArgs),
    /// Calibrate the clay twin (vibration amplitude, cohesion scale) against field draught.
    CalibrateField(field_cal::FieldCalArgs),
    /// Steady-state draught, vertical force and drawbar power at one operating point.
    Predict(predict::PredictArgs),
    /// Run a DEM scene file offline (or the built-in demo scene), writing its outputs.
    Sim(scene_run::SimArgs),
    /// Benchmarks of `bench-case.md`: particle-steps per second, memory, case-B blade force.
    Bench(bench::BenchArgs),
    /// Generate and save a virtual soil bin of a shipped soil (optionally with plants).
    Bin(bin_cmd::BinArgs),
    /// Calibrate soil contact parameters against a target angle of repose (response surface).
    Calibrate(calibrate::CalibrateArgs),
    /// Angle of repose at fixed soil parameters over several fills (mean and its uncertainty).
    Repose(calibrate::ReposeArgs),
    /// Sim-to-real gap diagnosis: where the twin disagrees with field data, and why.
    Gap(gap_cmd::GapArgs),
    /// Bag tools: info (topics, counts, time range) and recover (truncated/killed recordings).
    Bag(bag_cmd::BagArgs),
    /// Field data: import a field CSV (steady operating points or time series) as a bag.
    Field(bag_cmd::FieldArgs),
    /// Compare the twin with the field: per-point errors, response-surface statistics, plots.
    Compare(bag_cmd::CompareArgs),
    /// Replay a bag on DDS like `ros2 bag play` (`--rate`, `--clock`, `--topics`), or with
    /// `--drive` run the twin through its recorded setpoints and record the response.
    Replay(replay::ReplayArgs),
    /// Record DDS topics to a rosbag2/MCAP bag like `ros2 bag record` (default: the twin's topics).
    Record(ros::dds_recorder::RecordArgs),
    /// Replay speed benchmark: read and decode a bag (bag seconds per wall second).
    #[command(hide = true)]
    ReplaySpeed(replay::ReplaySpeedArgs),
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    logging::init(&cli.log)?;
    match cli.command {
        Command::Run(a) => run_cmd::run(a),
        Command::Predict(a) => predict::run(a),
        Command::CalibrateField(a) => field_cal::run(a),
        Command::Sim(a) => scene_run::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Repose(a) => calibrate::repose(a),
        Command::Gap(a) => gap_cmd::run(a),
        Command::Bin(a) => bin_cmd::run(a),
        Command::Bag(a) => bag_cmd::run_bag(a),
        Command::Field(a) => bag_cmd::run_field(a),
        Command::Compare(a) => bag_cmd::run_compare(a),
        Command::Replay(a) => replay::run(a),
        Command::Record(a) => ros::dds_recorder::run(a),
        Command::ReplaySpeed(a) => replay::speed(a),
    }
}
