//! Style models (DESIGN.md "Style models"): what `moodcast learn` writes and the transfer
//! reads. One JSON file per style; the shipped ones live in `config/styles/` and are
//! embedded in the binary ([`StyleModel::builtin`]).
//!
//! A model speaks the Kinect v2 joint set in the body-local frame (metres). For every
//! body-part class it has pairs of, and for every Kinect joint and axis the training
//! clips had, it keeps on one frequency axis (Hz, the bins of the analysis window):
//! - `delta`: the mean over pairs of `R^s − R^r`, the Welch amplitude of the styled clip
//!   minus that of the neutral clip, metres;
//! - `neutral`: the mean over pairs of `R^r`, metres (the `ratio` mode needs both sides:
//!   `R^s = neutral + delta`);
//! - `mean_offset_m`: the mean over pairs of `mean^s − mean^r`, the signed posture offset;
//! - `dc_magnitude_delta_m`: the mean over pairs of `|mean^s| − |mean^r|`, what the
//!   thesis' additive mode adds to the DC magnitude.
//!
//! A class is resampled once onto the bins of the window it is applied to
//! ([`StyleModel::resample`]): the whole clip offline (`style::positional::transfer::apply_channel`),
//! the analysis window once per style while streaming (`style::stream::library`).

mod json;

use crate::skeleton::{Body, KINECT_JOINT_COUNT, KinectJoint, Skeleton};
use crate::style::analysis::classes::BodyClass;
use crate::style::analysis::spectrum::{SpectrumError, resample_onto_bins};
use crate::style::v2::model::RotationModel;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The `format` string of a model file.
pub const MODEL_FORMAT: &str = "moodcast-style";
/// The model file version this build reads and writes.
pub const MODEL_VERSION: u32 = 2;
/// The skeleton every model speaks.
pub const MODEL_SKELETON: &str = "kinect-v2";

/// A coordinate axis of the body-local frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Along the hip line, left hip to right hip.
    X,
    /// World up.
    Y,
    /// Forward/backward (the Kinect's depth axis for a performer facing it).
    Z,
}

impl Axis {
    /// x, y, z.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    /// 0, 1, 2.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The component of `v` along this axis.
    pub fn of(self, v: glam::DVec3) -> f64 {
        match self {
            Axis::X => v.x,
            Axis::Y => v.y,
            Axis::Z => v.z,
        }
    }
}

/// Errors loading, validating or querying a model. Messages name the model (file).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{source_name}: cannot read: {error}")]
    Io {
        source_name: String,
        error: std::io::Error,
    },
    #[error("{source_name}: not a style model: {message}")]
    Syntax {
        source_name: String,
        message: String,
    },
    #[error("{source_name}: {message}")]
    Invalid {
        source_name: String,
        message: String,
    },
    #[error(
        "{source_name}: the model is for skeleton '{found}'; moodcast models speak '{MODEL_SKELETON}' (Kinect v2 joint names)"
    )]
    WrongSkeleton { source_name: String, found: String },
    #[error(
        "no shipped style named '{name}'; known styles: {known} (or give the path of a model .json; `moodcast learn` makes one from your own clips)"
    )]
    UnknownStyle { name: String, known: String },
    #[error("model '{model}' has no pairs of any body-part class")]
    NoClasses { model: String },
    #[error("cannot resample model '{model}': {reason}")]
    Resample { model: String, reason: String },
    #[error("cannot write {path}: {error}")]
    Write { path: String, error: std::io::Error },
}

/// How the spectra were taken: Welch segments of `window_frames` samples at `rate_hz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Analysis {
    /// Segment length, seconds (`window_frames / rate_hz`).
    pub window_s: f64,
    /// Sample rate the clips were resampled to before analysis, Hz.
    pub rate_hz: f64,
    /// Segment length, samples.
    pub window_frames: usize,
    /// Window function ("hann").
    pub window: String,
    /// Segment overlap, fraction (0.5).
    pub overlap: f64,
}

/// One channel (Kinect joint, axis) of one class, on the model's frequency axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelModel {
    /// Mean `R^s − R^r` per bin, metres.
    pub delta: Vec<f64>,
    /// Mean `R^r` per bin, metres (≥ 0).
    pub neutral: Vec<f64>,
    /// Mean `mean^s − mean^r`, metres.
    pub mean_offset_m: f64,
    /// Mean `|mean^s| − |mean^r|`, metres.
    pub dc_magnitude_delta_m: f64,
}

impl ChannelModel {
    /// Resamples `delta` and `neutral` from the model's axis `frequencies_hz` onto the
    /// bins `k·rate_hz/n`, `k = 0..=n/2` (linear in Hz; 0 beyond the model's range).
    /// `delta_out` and `neutral_out` need `n/2 + 1` values. Allocates nothing.
    fn resample_into(
        &self,
        frequencies_hz: &[f64],
        n: usize,
        rate_hz: f64,
        delta_out: &mut [f64],
        neutral_out: &mut [f64],
    ) -> Result<(), SpectrumError> {
        let bins = n / 2 + 1;
        for (what, len) in [
            ("delta output", delta_out.len()),
            ("neutral output", neutral_out.len()),
        ] {
            if len != bins {
                return Err(SpectrumError::Length {
                    what,
                    expected: bins,
                    found: len,
                });
            }
        }
        let df = rate_hz / n as f64;
        resample_onto_bins(frequencies_hz, &self.delta, df, delta_out)?;
        resample_onto_bins(frequencies_hz, &self.neutral, df, neutral_out)
    }
}

/// The three axes of one Kinect joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointModel {
    pub x: ChannelModel,
    pub y: ChannelModel,
    pub z: ChannelModel,
}

impl JointModel {
    /// The channel of `axis`.
    pub fn axis(&self, axis: Axis) -> &ChannelModel {
        match axis {
            Axis::X => &self.x,
            Axis::Y => &self.y,
            Axis::Z => &self.z,
        }
    }
}

/// The pairs of one body-part class, averaged.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassModel {
    /// How many pairs were averaged.
    pub pairs: usize,
    /// The actions of those pairs ("walk-left", "bow", ...).
    pub actions: Vec<String>,
    /// Per Kinect joint (SDK order); `None` for joints the training clips lacked.
    pub joints: [Option<JointModel>; KINECT_JOINT_COUNT],
}

impl ClassModel {
    /// The channel of `joint` and `axis`, if the training clips had that joint.
    pub fn channel(&self, joint: KinectJoint, axis: Axis) -> Option<&ChannelModel> {
        self.joints[joint.index()].as_ref().map(|j| j.axis(axis))
    }

    /// The channel of `joint`, or, when the model has none for it, that of its nearest
    /// Kinect ancestor that has one. The training data may lack extremities (the Bandai
    /// models have no head top and no hand ends: their End Sites are unreliable), while
    /// an input has them (Kinect's Head and HandLeft, NiTE2's hands): an extremity moves
    /// with the joint it hangs from, so it takes that joint's change.
    pub fn channel_or_ancestor(&self, joint: KinectJoint, axis: Axis) -> Option<&ChannelModel> {
        let mut k = Some(joint);
        while let Some(j) = k {
            if let Some(c) = self.channel(j, axis) {
                return Some(c);
            }
            k = j.parent();
        }
        None
    }
}

/// One training pair, as recorded in a model's provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairRecord {
    /// The action both clips perform ("walk-left").
    pub action: String,
    /// The styled clip (path relative to the data folder).
    pub styled: String,
    /// The neutral clip of the same action.
    pub neutral: String,
    /// The class the pair was filed under.
    pub class: BodyClass,
    /// Lower-body energy fraction of the neutral clip (see `style::analysis::classes`).
    pub lower_fraction: f64,
}

/// Where a model's data came from, and on what terms it may be used.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The dataset's name.
    pub dataset: String,
    /// The licence of the data and hence of the model (adapted material).
    pub licence: String,
    /// Who to credit.
    pub credit: String,
    /// What to cite.
    pub citation: String,
    /// Terms of use ("non-commercial use only").
    pub note: String,
    /// The command that made the model.
    pub command: String,
    /// The pairs, in the order they were learned.
    pub pairs: Vec<PairRecord>,
}

/// A learned style.
#[derive(Debug, Clone, PartialEq)]
pub struct StyleModel {
    /// The style's name ("angry").
    pub name: String,
    /// One line on what the style is.
    pub description: String,
    /// How the spectra were taken.
    pub analysis: Analysis,
    /// The frequency axis, Hz: `k·rate_hz/window_frames`, `k = 0..=window_frames/2`.
    pub frequencies_hz: Vec<f64>,
    /// Mean body size of the training actors, metres (see [`body_size_m`]).
    pub body_size_m: f64,
    /// Per class (index [`BodyClass::index`]); `None` when no pair had that class.
    pub classes: [Option<ClassModel>; 3],
    /// Engine v2's data: per training action, its neutral and styled clips' descriptors.
    pub rotations: RotationModel,
    /// Where the data came from.
    pub provenance: Provenance,
}

// ---- the file -------------------------------------------------------------------

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClassFile {
    pairs: usize,
    actions: Vec<String>,
    joints: BTreeMap<String, JointModel>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    format: String,
    version: u32,
    name: String,
    #[serde(default)]
    description: String,
    skeleton: String,
    analysis: Analysis,
    frequencies_hz: Vec<f64>,
    body_size_m: f64,
    classes: BTreeMap<BodyClass, ClassFile>,
    rotations: RotationModel,
    provenance: Provenance,
}

/// The shipped models (`config/styles/*.json`, learned from the Bandai Namco Research
/// Motiondataset, CC BY-NC 4.0, non-commercial use), embedded at build time so that
/// `--emotion angry` works from any directory. Parsed on demand.
const BUILTIN: &[(&str, &str)] = &[
    ("active", include_str!("../../config/styles/active.json")),
    ("angry", include_str!("../../config/styles/angry.json")),
    (
        "childish",
        include_str!("../../config/styles/childish.json"),
    ),
    (
        "chimpira",
        include_str!("../../config/styles/chimpira.json"),
    ),
    (
        "feminine",
        include_str!("../../config/styles/feminine.json"),
    ),
    ("giant", include_str!("../../config/styles/giant.json")),
    ("happy", include_str!("../../config/styles/happy.json")),
    (
        "masculinity",
        include_str!("../../config/styles/masculinity.json"),
    ),
    ("musical", include_str!("../../config/styles/musical.json")),
    (
        "not-confident",
        include_str!("../../config/styles/not-confident.json"),
    ),
    ("old", include_str!("../../config/styles/old.json")),
    ("proud", include_str!("../../config/styles/proud.json")),
    ("sad", include_str!("../../config/styles/sad.json")),
    ("tired", include_str!("../../config/styles/tired.json")),
];

fn round6(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { 0.0 } else { v };
    }
    format!("{v:.5e}").parse().unwrap_or(v)
}

/// Four significant digits: engine v2's spectra and postures (a Welch estimate from a
/// few seconds of motion is not known to better than a percent).
fn round4(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { 0.0 } else { v };
    }
    format!("{v:.3e}").parse().unwrap_or(v)
}

fn round_channel(c: &ChannelModel) -> ChannelModel {
    ChannelModel {
        delta: c.delta.iter().copied().map(round6).collect(),
        neutral: c.neutral.iter().copied().map(round6).collect(),
        mean_offset_m: round6(c.mean_offset_m),
        dc_magnitude_delta_m: round6(c.dc_magnitude_delta_m),
    }
}

impl StyleModel {
    /// Parses and validates a model; `source_name` (a path, or `builtin:angry`) is used
    /// in error messages.
    pub fn from_json(text: &str, source_name: &str) -> Result<StyleModel, ModelError> {
        let invalid = |message: String| ModelError::Invalid {
            source_name: source_name.to_string(),
            message,
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ModelError::Syntax {
                source_name: source_name.to_string(),
                message: e.to_string(),
            })?;
        // Look at the identity fields first so a wrong file gets a plain message.
        match value.get("format").and_then(|f| f.as_str()) {
            Some(MODEL_FORMAT) => {}
            other => {
                return Err(ModelError::Syntax {
                    source_name: source_name.to_string(),
                    message: format!("\"format\" is {other:?}, expected \"{MODEL_FORMAT}\""),
                });
            }
        }
        if let Some(s) = value.get("skeleton").and_then(|s| s.as_str())
            && s != MODEL_SKELETON
        {
            return Err(ModelError::WrongSkeleton {
                source_name: source_name.to_string(),
                found: s.to_string(),
            });
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == u64::from(MODEL_VERSION) => {}
            found => {
                let command = value
                    .pointer("/provenance/command")
                    .and_then(|c| c.as_str())
                    .filter(|c| !c.is_empty())
                    .unwrap_or("moodcast learn --name NAME --styled STYLED --neutral NEUTRAL --out FILE.json");
                let found = found.map_or_else(|| "missing".to_string(), |v| v.to_string());
                return Err(invalid(format!(
                    "model version {found} is not supported; this build reads version {MODEL_VERSION} (engine v2 keeps every training action's clips, which older models lack). Regenerate the model from its pairs with: {command}"
                )));
            }
        }
        let file: ModelFile = serde_json::from_value(value).map_err(|e| ModelError::Syntax {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        let a = &file.analysis;
        if !(a.rate_hz.is_finite() && a.rate_hz > 0.0) || a.window_frames < 2 {
            return Err(invalid(format!(
                "analysis: rate_hz {} and window_frames {} must be > 0 and >= 2",
                a.rate_hz, a.window_frames
            )));
        }
        let bins = a.window_frames / 2 + 1;
        if file.frequencies_hz.len() != bins {
            return Err(invalid(format!(
                "frequencies_hz has {} values, expected window_frames/2 + 1 = {bins}",
                file.frequencies_hz.len()
            )));
        }
        if file.frequencies_hz.first() != Some(&0.0)
            || file
                .frequencies_hz
                .windows(2)
                .any(|w| !(w[1] > w[0] && w[1].is_finite()))
        {
            return Err(invalid(
                "frequencies_hz must start at 0 and rise strictly".into(),
            ));
        }
        if !(file.body_size_m.is_finite() && file.body_size_m > 0.0) {
            return Err(invalid(format!(
                "body_size_m is {}, expected metres > 0",
                file.body_size_m
            )));
        }
        let mut classes: [Option<ClassModel>; 3] = [None, None, None];
        for (class, cf) in file.classes {
            let mut joints: [Option<JointModel>; KINECT_JOINT_COUNT] = Default::default();
            for (name, jm) in cf.joints {
                let Some(k) = KinectJoint::from_name(&name) else {
                    return Err(invalid(format!(
                        "classes.{class}.joints: '{name}' is not a Kinect v2 joint name"
                    )));
                };
                for axis in Axis::ALL {
                    let c = jm.axis(axis);
                    let at = format!(
                        "classes.{class}.joints.{name}.{}",
                        ["x", "y", "z"][axis.index()]
                    );
                    if c.delta.len() != bins || c.neutral.len() != bins {
                        return Err(invalid(format!(
                            "{at}: delta has {} and neutral {} values, expected {bins} (one per frequency)",
                            c.delta.len(),
                            c.neutral.len()
                        )));
                    }
                    if c.delta.iter().chain(&c.neutral).any(|v| !v.is_finite())
                        || !c.mean_offset_m.is_finite()
                        || !c.dc_magnitude_delta_m.is_finite()
                    {
                        return Err(invalid(format!("{at}: non-finite value")));
                    }
                    if c.neutral.iter().any(|v| *v < 0.0) {
                        return Err(invalid(format!("{at}: negative neutral amplitude")));
                    }
                }
                joints[k.index()] = Some(jm);
            }
            classes[class.index()] = Some(ClassModel {
                pairs: cf.pairs,
                actions: cf.actions,
                joints,
            });
        }
        if classes.iter().all(Option::is_none) {
            return Err(ModelError::NoClasses {
                model: source_name.to_string(),
            });
        }
        file.rotations.validate(bins).map_err(invalid)?;
        Ok(StyleModel {
            name: file.name,
            description: file.description,
            analysis: file.analysis,
            frequencies_hz: file.frequencies_hz,
            body_size_m: file.body_size_m,
            classes,
            rotations: file.rotations,
            provenance: file.provenance,
        })
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<StyleModel, ModelError> {
        let source_name = path.display().to_string();
        let text = crate::file_limits::read_small_text(path).map_err(|error| ModelError::Io {
            source_name: source_name.clone(),
            error,
        })?;
        Self::from_json(&text, &source_name)
    }

    /// The model as JSON text: objects indented, number arrays on one line, every number
    /// rounded (6 significant digits, 4 in engine v2's part), so that regenerating a model from the same data
    /// gives the same bytes.
    pub fn to_json(&self) -> String {
        let classes = BodyClass::ALL
            .iter()
            .filter_map(|&c| {
                let cm = self.classes[c.index()].as_ref()?;
                let joints = KinectJoint::ALL
                    .iter()
                    .filter_map(|&k| {
                        let j = cm.joints[k.index()].as_ref()?;
                        Some((
                            k.name().to_string(),
                            JointModel {
                                x: round_channel(&j.x),
                                y: round_channel(&j.y),
                                z: round_channel(&j.z),
                            },
                        ))
                    })
                    .collect();
                Some((
                    c,
                    ClassFile {
                        pairs: cm.pairs,
                        actions: cm.actions.clone(),
                        joints,
                    },
                ))
            })
            .collect();
        let mut provenance = self.provenance.clone();
        for p in &mut provenance.pairs {
            p.lower_fraction = round6(p.lower_fraction);
        }
        let file = ModelFile {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            name: self.name.clone(),
            description: self.description.clone(),
            skeleton: MODEL_SKELETON.into(),
            analysis: Analysis {
                window_s: round6(self.analysis.window_s),
                rate_hz: round6(self.analysis.rate_hz),
                ..self.analysis.clone()
            },
            frequencies_hz: self.frequencies_hz.iter().copied().map(round6).collect(),
            body_size_m: round6(self.body_size_m),
            classes,
            rotations: self.rotations.map_numbers(&round4),
            provenance,
        };
        let mut out = Vec::new();
        let mut ser =
            serde_json::Serializer::with_formatter(&mut out, json::CompactArrays::default());
        // Serialising plain structs of strings and finite numbers into memory cannot fail.
        if file.serialize(&mut ser).is_err() {
            return String::new();
        }
        out.push(b'\n');
        String::from_utf8(out).unwrap_or_default()
    }

    /// Writes the model to `path` (see [`StyleModel::to_json`]).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        std::fs::write(path, self.to_json()).map_err(|error| ModelError::Write {
            path: path.display().to_string(),
            error,
        })
    }

    /// The names of the shipped styles, sorted.
    pub fn builtin_names() -> Vec<&'static str> {
        let mut names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        names.sort_unstable();
        names
    }

    /// A shipped style by name. Unknown names are an error listing the known ones.
    pub fn builtin(name: &str) -> Result<StyleModel, ModelError> {
        match BUILTIN.iter().find(|(n, _)| *n == name) {
            Some((n, text)) => Self::from_json(text, &format!("config/styles/{n}.json (built in)")),
            None => Err(ModelError::UnknownStyle {
                name: name.to_string(),
                known: Self::builtin_names().join(", "),
            }),
        }
    }

    /// A shipped style name or a path to a model file (anything ending in `.json` or
    /// naming an existing file is a path).
    pub fn resolve(name_or_path: &str) -> Result<StyleModel, ModelError> {
        let p = Path::new(name_or_path);
        if name_or_path.ends_with(".json")
            || (p.is_file() && !BUILTIN.iter().any(|(n, _)| *n == name_or_path))
        {
            Self::load(p)
        } else {
            Self::builtin(name_or_path)
        }
    }

    /// The model of `class`, if the model has pairs of it.
    pub fn class_model(&self, class: BodyClass) -> Option<&ClassModel> {
        self.classes[class.index()].as_ref()
    }

    /// The class to use for an input of class `wanted`: `wanted` itself when the model has
    /// pairs of it, else the first of [`BodyClass::fallbacks`] it has.
    pub fn pick_class(&self, wanted: BodyClass) -> Option<(BodyClass, &ClassModel)> {
        wanted
            .fallbacks()
            .into_iter()
            .find_map(|c| self.class_model(c).map(|m| (c, m)))
    }

    /// The channel of `class`, `joint`, `axis` on the model's own axis.
    pub fn channel(
        &self,
        class: BodyClass,
        joint: KinectJoint,
        axis: Axis,
    ) -> Option<&ChannelModel> {
        self.class_model(class)?.channel(joint, axis)
    }

    /// The classes the model has pairs of.
    pub fn available_classes(&self) -> Vec<BodyClass> {
        BodyClass::ALL
            .into_iter()
            .filter(|c| self.class_model(*c).is_some())
            .collect()
    }

    /// Resamples class `class` onto the bins of an `n`-sample window at `rate_hz` (made once
    /// per style and window; applied per window without allocation).
    pub fn resample(
        &self,
        class: BodyClass,
        n: usize,
        rate_hz: f64,
    ) -> Result<ResampledClass, ModelError> {
        let fail = |reason: String| ModelError::Resample {
            model: self.name.clone(),
            reason,
        };
        if n < 2 || !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(fail(format!(
                "a window of {n} samples at {rate_hz} Hz; need >= 2 samples and a rate > 0"
            )));
        }
        let Some(cm) = self.class_model(class) else {
            return Err(fail(format!(
                "it has no {class} pairs; it has {}",
                self.available_classes()
                    .iter()
                    .map(|c| c.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        };
        let bins = n / 2 + 1;
        let mut channels = Vec::with_capacity(KINECT_JOINT_COUNT * 3);
        for k in KinectJoint::ALL {
            for axis in Axis::ALL {
                channels.push(match cm.channel_or_ancestor(k, axis) {
                    Some(c) => {
                        let mut r = ResampledChannel {
                            delta: vec![0.0; bins],
                            neutral: vec![0.0; bins],
                            mean_offset_m: c.mean_offset_m,
                            dc_magnitude_delta_m: c.dc_magnitude_delta_m,
                        };
                        c.resample_into(
                            &self.frequencies_hz,
                            n,
                            rate_hz,
                            &mut r.delta,
                            &mut r.neutral,
                        )
                        .map_err(|e| fail(e.to_string()))?;
                        Some(r)
                    }
                    None => None,
                });
            }
        }
        Ok(ResampledClass {
            class,
            n,
            rate_hz,
            channels,
        })
    }
}

/// One channel resampled onto a window's bins (`n/2 + 1` values each).
#[derive(Debug, Clone, PartialEq)]
pub struct ResampledChannel {
    /// `R^s − R^r` per bin, metres (0 above the model's frequency range).
    pub delta: Vec<f64>,
    /// `R^r` per bin, metres.
    pub neutral: Vec<f64>,
    /// Signed posture offset `mean^s − mean^r`, metres.
    pub mean_offset_m: f64,
    /// `|mean^s| − |mean^r|`, metres (thesis mode's DC).
    pub dc_magnitude_delta_m: f64,
}

/// A class of a model on the bins of one window length and rate.
#[derive(Debug, Clone, PartialEq)]
pub struct ResampledClass {
    /// The class.
    pub class: BodyClass,
    /// Window length, samples.
    pub n: usize,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    channels: Vec<Option<ResampledChannel>>,
}

impl ResampledClass {
    /// The channel of `joint` and `axis`, if the model has it.
    pub fn channel(&self, joint: KinectJoint, axis: Axis) -> Option<&ResampledChannel> {
        self.channels
            .get(joint.index() * 3 + axis.index())
            .and_then(Option::as_ref)
    }

    /// Number of bins per channel, `n/2 + 1`.
    pub fn bins(&self) -> usize {
        self.n / 2 + 1
    }
}

/// The body size moodcast scales style deltas by, metres: the mean over bodies of leg
/// length (hip–knee–ankle, mean of both sides) plus the straight pelvis–neck distance
/// (pelvis: SpineBase, or the hips' midpoint for NiTE2). Every supported skeleton has
/// those joints (Kinect v2, NiTE2, BVH through a joint map). `None` when no body has them
/// finite.
pub fn body_size_m<'a>(
    skeleton: &Skeleton,
    bodies: impl IntoIterator<Item = &'a Body>,
) -> Option<f64> {
    use KinectJoint::*;
    let mut sum = 0.0;
    let mut count = 0usize;
    for body in bodies {
        let pos = |k: KinectJoint| {
            skeleton
                .kinect_index(k)
                .and_then(|i| body.joints.get(i))
                .map(|j| j.position)
                .filter(|p| p.is_finite())
        };
        let leg = |h, k, a| -> Option<f64> {
            let (h, k, a) = (pos(h)?, pos(k)?, pos(a)?);
            Some(h.distance(k) + k.distance(a))
        };
        let legs = match (
            leg(HipLeft, KneeLeft, AnkleLeft),
            leg(HipRight, KneeRight, AnkleRight),
        ) {
            (Some(l), Some(r)) => (l + r) * 0.5,
            (Some(l), None) => l,
            (None, Some(r)) => r,
            (None, None) => continue,
        };
        let (Some(pelvis), Some(neck)) = (
            crate::skeleton::BodyFrame::pelvis(skeleton, body),
            pos(Neck),
        ) else {
            continue;
        };
        let size = legs + pelvis.distance(neck);
        if size.is_finite() && size > 0.0 {
            sum += size;
            count += 1;
        }
    }
    (count > 0).then(|| sum / count as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(bins: usize, d: f64) -> ChannelModel {
        ChannelModel {
            delta: (0..bins).map(|k| d * k as f64).collect(),
            neutral: vec![0.01; bins],
            mean_offset_m: -0.02,
            dc_magnitude_delta_m: 0.003,
        }
    }

    fn tiny_model() -> StyleModel {
        let bins = 5;
        let mut joints: [Option<JointModel>; KINECT_JOINT_COUNT] = Default::default();
        joints[KinectJoint::ElbowLeft.index()] = Some(JointModel {
            x: channel(bins, 0.001),
            y: channel(bins, 0.002),
            z: channel(bins, 1.0 / 3.0),
        });
        StyleModel {
            name: "test".into(),
            description: "a test".into(),
            analysis: Analysis {
                window_s: 8.0 / 30.0,
                rate_hz: 30.0,
                window_frames: 8,
                window: "hann".into(),
                overlap: 0.5,
            },
            frequencies_hz: (0..bins).map(|k| k as f64 * 30.0 / 8.0).collect(),
            body_size_m: 1.2,
            classes: [
                None,
                None,
                Some(ClassModel {
                    pairs: 2,
                    actions: vec!["walk".into()],
                    joints,
                }),
            ],
            rotations: Default::default(),
            provenance: Provenance {
                dataset: "synthetic".into(),
                pairs: vec![PairRecord {
                    action: "walk".into(),
                    styled: "a.bvh".into(),
                    neutral: "b.bvh".into(),
                    class: BodyClass::WholeBody,
                    lower_fraction: 0.512345678,
                }],
                ..Provenance::default()
            },
        }
    }

    #[test]
    fn json_round_trips_rounded_and_is_stable() {
        let m = tiny_model();
        let text = m.to_json();
        assert!(
            text.contains("\"delta\": [0.0, 0.333333, 0.666667, 1.0, 1.33333]"),
            "{text}"
        );
        let back = StyleModel::from_json(&text, "t.json").unwrap();
        assert_eq!(back.to_json(), text);
        assert_eq!(
            back.pick_class(BodyClass::UpperBody).unwrap().0,
            BodyClass::WholeBody
        );
        assert_eq!(back.available_classes(), vec![BodyClass::WholeBody]);
        let c = back
            .channel(BodyClass::WholeBody, KinectJoint::ElbowLeft, Axis::Y)
            .unwrap();
        assert_eq!(c.mean_offset_m, -0.02);
        assert!(
            back.channel(BodyClass::WholeBody, KinectJoint::Head, Axis::Y)
                .is_none()
        );
    }

    #[test]
    fn resampling_onto_a_finer_window_interpolates_in_hz() {
        let m = tiny_model();
        // 16 samples at 30 Hz: bins every 1.875 Hz, twice as fine as the model's 3.75 Hz.
        let r = m.resample(BodyClass::WholeBody, 16, 30.0).unwrap();
        assert_eq!(r.bins(), 9);
        let c = r.channel(KinectJoint::ElbowLeft, Axis::X).unwrap();
        assert!((c.delta[2] - 0.001).abs() < 1e-15);
        assert!((c.delta[3] - 0.0015).abs() < 1e-15);
        assert!((c.delta[8] - 0.004).abs() < 1e-15);
        // 60 Hz: bins above the model's 15 Hz get no delta.
        let r = m.resample(BodyClass::WholeBody, 8, 60.0).unwrap();
        let c = r.channel(KinectJoint::ElbowLeft, Axis::X).unwrap();
        assert_eq!(c.delta[4], 0.0);
        assert!(
            m.resample(BodyClass::UpperBody, 16, 30.0)
                .unwrap_err()
                .to_string()
                .contains("whole-body")
        );
        assert!(m.resample(BodyClass::WholeBody, 1, 30.0).is_err());
    }

    #[test]
    fn bad_model_files_are_clear_errors() {
        let good = tiny_model().to_json();
        let e = StyleModel::from_json(&good.replace("\"kinect-v2\"", "\"nite2\""), "m.json")
            .unwrap_err();
        assert!(matches!(e, ModelError::WrongSkeleton { .. }), "{e}");
        assert!(e.to_string().contains("nite2"));
        let e = StyleModel::from_json("{}", "m.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.json") && e.contains("format"), "{e}");
        let e = StyleModel::from_json("not json", "m.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("m.json"), "{e}");
        let e = StyleModel::from_json(&good.replace("\"ElbowLeft\"", "\"Elbow_L\""), "m.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("Elbow_L"), "{e}");
        let e = StyleModel::from_json(
            &good.replace("\"neutral\": [0.01,", "\"neutral\": ["),
            "m.json",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("expected 5"), "{e}");
        let e = StyleModel::from_json(
            &good.replace("\"body_size_m\": 1.2", "\"body_size_m\": -1"),
            "m.json",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("body_size_m"), "{e}");
        let e = StyleModel::builtin("fear").unwrap_err().to_string();
        assert!(e.contains("no shipped style named 'fear'"), "{e}");
    }
}
