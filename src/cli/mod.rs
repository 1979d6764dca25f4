//! The command line: one file per subcommand. Each file has a clap `Args` struct and a
//! `run` function that does its work through the library. `src/main.rs` only parses and
//! calls [`run`].

use crate::config::Config;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

// Subcommand modules (one per file).
pub mod evaluate;
pub mod extend;
pub mod features;
pub mod learn;
pub mod stylize;
pub mod convert;
pub mod inspect;
pub mod stream;
pub mod plot;
pub mod render;
// [cli-modules]

/// moodcast adds emotion to human motion while it happens.
///
/// It reads skeletons live from a Kinect (OpenNI2 + NiTE2), from other trackers over OSC,
/// or from recorded files (BVH, Kinect v2 CSV, .mcr), makes them angry, happy, sad or any
/// style learned from data (spectral style transfer), and sends them over OSC/UDP to the
/// tools that animate avatars (VMC receivers, OSCeleton consumers, VRChat, Blender).
///
/// With no subcommand, moodcast streams the bundled recording to 127.0.0.1:9000 in its
/// native OSC schema (try `oscdump 9000` in another terminal).
#[derive(Debug, Parser)]
#[command(name = "moodcast", version, about, long_about, propagate_version = true)]
pub struct Cli {
    /// Configuration file (TOML); default: the built-in config/default.toml.
    #[arg(long, global = true, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// More log output (-v: debug, -vv: trace). RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,

    /// Only warnings and errors.
    #[arg(short, long, global = true)]
    pub quiet: bool,

    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Measure style transfer on actions left out of learning (leave-one-action-out).
    Evaluate(evaluate::Args),
    /// Loop a cyclic action (walk, wave) to any length with a cross-faded seam.
    Extend(extend::Args),
    /// Print the kinematic emotion cues of a clip (speed, elbow angles, head tilt, ...).
    Features(features::Args),
    /// Learn a style model from pairs of clips (styled and neutral, same action).
    Learn(learn::Args),
    /// Add an emotion (or any learned style) to a recorded clip.
    Stylize(stylize::Args),
    /// Stream skeletons to OSC targets, stylized on the way (the default command).
    Stream(stream::StreamArgs),
    /// Show what a motion file holds.
    Inspect(inspect::InspectArgs),
    /// Convert a motion file (.bvh, .csv, .mcr) to .mcr, .csv or .bvh.
    Convert(convert::ConvertArgs),
    /// Render clips as stick figures side by side (animated GIF or PNG contact sheet).
    Render(render::Args),
    /// Plot spectra, style models and kinematic cues (PNG).
    Plot(plot::Args),
    // [cli-commands]
}

/// Loads the configuration and runs the chosen subcommand (default: `stream`).
pub fn run(cli: Cli) -> anyhow::Result<()> {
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
        // [cli-dispatch]
    }
}

fn default_command() -> Command {
    Command::Stream(stream::StreamArgs::default())
}
