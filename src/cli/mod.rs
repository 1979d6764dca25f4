//! The command line: one file per subcommand. Each file has a clap `Args` struct and a
//! `run` function that does its work through the library. `src/main.rs` only parses and
//! calls [`run`].

use crate::config::Config;
use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;

// Subcommand modules (one per file).
pub mod checks;
pub mod convert;
pub mod devices;
pub mod evaluate;
pub mod extend;
pub mod features;
pub mod input;
pub mod inspect;
pub mod learn;
pub mod plot;
pub mod progress;
pub mod record;
pub mod render;
pub mod shell;
pub mod stream;
pub mod stream_fidelity;
pub mod study;
pub mod stylize;
// [cli-modules]

pub use checks::{MAX_ANALYSIS_RATE_HZ, parse_size};
pub(crate) use checks::{check_analysis, check_out};

/// moodcast adds emotion to human motion while it happens.
///
/// It reads skeletons live from a Kinect (OpenNI2 + NiTE2), from other trackers over OSC,
/// or from recorded files (BVH, Kinect v2 CSV, .mcr), makes them angry, happy, sad or any
/// style learned from data (spectral style transfer), and sends them over OSC/UDP to the
/// tools that animate avatars (VMC receivers, OSCeleton consumers, VRChat, Blender).
///
/// With no subcommand, moodcast streams the bundled recording to 127.0.0.1:9010 in its
/// native OSC schema (try `oscdump 9010` in another terminal).
#[derive(Debug, Parser)]
#[command(
    name = "moodcast",
    version,
    about,
    long_about,
    propagate_version = true
)]
pub struct Cli {
    /// Configuration file (TOML); default: the built-in config/default.toml.
    #[arg(long, global = true, value_name = "FILE", display_order = 1000)]
    pub config: Option<PathBuf>,

    /// More log output (-v: debug, -vv: trace). RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count, display_order = 1001)]
    pub verbose: u8,

    /// Only warnings and errors.
    #[arg(short, long, global = true, display_order = 1002)]
    pub quiet: bool,

    /// Largest motion file read, MiB (BVH, CSV, .mcr); bigger files are refused before
    /// they are read. Config files, joint maps and style models have a 16 MiB limit.
    #[arg(long, global = true, value_name = "MIB", default_value_t = 256,
          value_parser = clap::value_parser!(u64).range(1..=1 << 20), display_order = 1003)]
    pub max_input_mb: u64,

    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands, live ones first. Each one's help text is its `Args` struct's doc
/// comment (with examples), so the variants carry none.
#[derive(Debug, Subcommand)]
pub enum Command {
    Stream(stream::StreamArgs),
    Record(record::Args),
    Devices(devices::Args),
    Stylize(stylize::Args),
    Learn(learn::Args),
    Extend(extend::Args),
    Features(features::Args),
    Evaluate(evaluate::Args),
    StreamFidelity(stream_fidelity::Args),
    Render(render::Args),
    Plot(plot::Args),
    Inspect(inspect::InspectArgs),
    Convert(convert::ConvertArgs),
    Completions(shell::CompletionsArgs),
    Man(shell::ManArgs),
    Study(study::Args),
    // [cli-commands]
}

/// Loads the configuration and runs the chosen subcommand (default: `stream`).
pub fn run(cli: Cli) -> anyhow::Result<()> {
    crate::file_limits::set_max_input_bytes(cli.max_input_mb << 20);
    let config = Config::load(cli.config.as_deref())?;
    let command = cli.command.unwrap_or_else(default_command);
    match command {
        Command::Evaluate(args) => evaluate::run(args, &config),
        Command::Extend(args) => extend::run(args, &config),
        Command::Features(args) => features::run(args, &config),
        Command::Learn(args) => learn::run(args, &config),
        Command::Stylize(args) => stylize::run(args, &config),
        Command::Stream(args) => stream::run(args, &config),
        Command::Inspect(args) => inspect::run(args, &config),
        Command::Convert(args) => convert::run(args, &config),
        Command::Render(args) => render::run(args, &config),
        Command::Plot(args) => plot::run(args, &config),
        Command::Devices(args) => devices::run(args, &config),
        Command::Record(args) => record::run(args, &config),
        Command::StreamFidelity(args) => stream_fidelity::run(args, &config),
        Command::Completions(args) => shell::completions(args, Cli::command()),
        Command::Man(args) => shell::man(args, Cli::command()),
        Command::Study(args) => study::run(args, &config),
        // [cli-dispatch]
    }
}

fn default_command() -> Command {
    Command::Stream(stream::StreamArgs::default())
}
