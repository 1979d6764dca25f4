//! `moodcast features FILE [--compare OTHER] [--json]`: the kinematic emotion cues of a
//! clip (walking speed, elbow angles, head and trunk inclination, ...; see
//! `style::analysis::features`), or how they change between two clips.

use crate::config::Config;
use crate::style::analysis::features::{
    Features, compare, comparison_table, compute, compute_body,
};
use std::path::{Path, PathBuf};

/// Print a clip's kinematic emotion cues (speed, elbow angles, tilt, ...).
///
/// Cues (thesis Table 4.2 and the gait literature): walking speed, elbow angle mean and
/// range, elbow extension velocity, wrist speed, head and trunk inclination, hand spread
/// sideways, forward reach, hand height, pelvis bounce. A cue whose joints the skeleton
/// lacks prints as `-` (`null` in JSON).
///
/// Example: moodcast features fixtures/bandai-namco/dataset-1_walk-left_normal_001.bvh --compare fixtures/bandai-namco/dataset-1_walk-left_sad_001.bvh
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
    pub read: super::input::ReadArgs,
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
