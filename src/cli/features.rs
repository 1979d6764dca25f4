//! `moodcast features FILE [--compare OTHER] [--json]`: the kinematic emotion cues of a
//! clip (walking speed, elbow angles, head and trunk inclination, ...; see
//! `style::features`), or how they change between two clips.

use crate::config::Config;
use crate::formats::{ReadOptions, read_clip};
use crate::skeleton::{Clip, JointMap};
use crate::style::features::{Features, compare, comparison_table, compute, compute_body};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Print a clip's kinematic emotion cues (speed, elbow angles, tilt, ...).
///
/// Cues (thesis Table 4.2 and the gait literature): walking speed, elbow angle mean and
/// range, elbow extension velocity, wrist speed, head and trunk inclination, hand spread
/// sideways, forward reach, hand height, pelvis bounce. A cue whose joints the skeleton
/// lacks prints as `-` (`null` in JSON).
///
/// Example: moodcast features walk_neutral.bvh --compare walk_sad.bvh
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The clip: .bvh, .csv (Kinect v2) or .mcr.
    pub file: PathBuf,
    /// Also measure this clip and print both with the change (absolute and %).
    #[arg(long, value_name = "OTHER")]
    pub compare: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Measure this body id (default: the first body of the clip).
    #[arg(long, value_name = "ID")]
    pub body: Option<u32>,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// How motion files are read (shared by the commands of this group).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ReadArgs {
    /// Joint map for BVH files: a shipped map's name (bandai-namco, cmu) or a .toml file
    /// (default: the shipped map that fits).
    #[arg(long, value_name = "NAME|FILE")]
    pub joint_map: Option<String>,
    /// BVH length unit in metres (default: the joint map's, else guessed from the figure).
    #[arg(long, value_name = "METRES")]
    pub bvh_unit: Option<f64>,
}

impl ReadArgs {
    /// The reader options these flags ask for.
    pub fn options(&self) -> anyhow::Result<ReadOptions> {
        let joint_map = match &self.joint_map {
            Some(m) => Some(JointMap::by_name_or_path(m).context("--joint-map")?),
            None => None,
        };
        if let Some(u) = self.bvh_unit
            && !(u.is_finite() && u > 0.0)
        {
            anyhow::bail!("--bvh-unit {u}: expected a length in metres > 0 (0.01 for centimetres)");
        }
        Ok(ReadOptions {
            bvh_unit_m: self.bvh_unit,
            joint_map,
        })
    }

    /// Reads `path`, logging the reader's warnings.
    pub fn read(&self, path: &Path) -> anyhow::Result<Clip> {
        let (clip, _report) = read_clip(path, &self.options()?)?;
        Ok(clip)
    }
}

pub fn run(args: Args, _config: &Config) -> anyhow::Result<()> {
    let measure = |path: &Path| -> anyhow::Result<Features> {
        let clip = args.read.read(path)?;
        Ok(match args.body {
            Some(id) => compute_body(&clip, id)?,
            None => compute(&clip)?,
        })
    };
    let a = measure(&args.file)?;
    match &args.compare {
        None => {
            if args.json {
                println!("{}", serde_json::to_string_pretty(&a)?);
            } else {
                print!("{}", a.table());
            }
        }
        Some(other) => {
            let b = measure(other)?;
            if args.json {
                let doc = serde_json::json!({
                    "a": a,
                    "b": b,
                    "changes": compare(&a, &b),
                });
                println!("{}", serde_json::to_string_pretty(&doc)?);
            } else {
                print!("{}", comparison_table(&a, &b));
            }
        }
    }
    Ok(())
}
