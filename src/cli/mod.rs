//! The command line: one file per subcommand. Each file has a clap `Args` struct and a
//! `run` function that does its work through the library. `src/main.rs` only parses and
//! calls [`run`].

use crate::config::Config;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

// Subcommand modules (one per file).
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
    // [cli-commands]
}

/// Loads the configuration and runs the chosen subcommand (default: `stream`).
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let config = Config::load(cli.config.as_deref())?;
    let command = cli.command.unwrap_or_else(default_command);
    match command {
        // [cli-dispatch]
    }
}

fn default_command() -> Command {
    todo_default_command()
}

fn todo_default_command() -> Command {
    unreachable!("no subcommands yet")
}
