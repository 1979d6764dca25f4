//! Learning a style from pairs of clips: the same action performed in the style and in
//! neutral (DESIGN.md "Style models"; `moodcast learn`).
//!
//! Each clip is taken into the body-local frame, resampled onto the model's rate
//! ([`LearnOptions::rate_hz`]), and every channel (Kinect joint through the skeleton's
//! joint map, axis) gets a Welch amplitude spectrum on the analysis window's bins
//! ([`LearnOptions::window_s`]: Hann, 50 % overlap, mean removed) and its mean. A pair
//! gives `R^s − R^r`, `R^r`, `mean^s − mean^r` and `|mean^s| − |mean^r|`; the model
//! averages them over the pairs of each body-part class (the class of a pair is that of
//! its neutral clip). Because the spectra are Welch averages on a fixed window, the model
//! does not depend on one clip's length and matches what the streaming stage's analysis
//! window sees.
//!
//! A pairs list is a TOML file ([`PairsFile`]); [`analyze_pair`] and
//! [`model_from_pairs`] let a caller (the leave-one-action-out evaluation) analyse each
//! pair once and learn from any subset.

use crate::formats::{FormatError, ReadOptions, read_clip};
use crate::skeleton::{Clip, JointMap, JointMapError, KINECT_JOINT_COUNT, KinectJoint};
use crate::style::analysis::classes::{BodyClass, ClassThresholds};
use crate::style::analysis::spectrum::{SpectrumError, WelchAnalyzer};
use crate::style::analysis::tracks::{LocalTracks, TrackError};
use crate::style::model::{
    Analysis, Axis, ChannelModel, ClassModel, JointModel, PairRecord, Provenance, StyleModel,
    body_size_m,
};
use crate::style::v2::analysis::{Deviations, describe};
use crate::style::v2::model::{ClipDescriptor, RotationModel};
use crate::style::v2::pose::{BodyPose, PoseError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How spectra are taken for a model.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnOptions {
    /// Analysis window, seconds (the streaming window; 2 s by default).
    pub window_s: f64,
    /// Clips are resampled to this rate before analysis, Hz.
    pub rate_hz: f64,
    /// Thresholds for filing a pair under a body-part class.
    pub thresholds: ClassThresholds,
}

impl Default for LearnOptions {
    fn default() -> LearnOptions {
        LearnOptions {
            window_s: 2.0,
            rate_hz: 30.0,
            thresholds: ClassThresholds::default(),
        }
    }
}

impl LearnOptions {
    /// The analysis window in samples, `round(window_s · rate_hz)`.
    pub fn window_frames(&self) -> usize {
        (self.window_s * self.rate_hz).round().max(0.0) as usize
    }

    /// [`LearnOptions::window_frames`], if the window holds at least 4 samples at a rate
    /// above 0.
    fn checked_window_frames(&self) -> Result<usize, LearnError> {
        let frames = self.window_frames();
        if frames < 4 || !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(LearnError::Window {
                window_s: self.window_s,
                rate_hz: self.rate_hz,
                frames,
            });
        }
        Ok(frames)
    }
}

/// Why a style cannot be learned.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error(
        "analysis window {window_s} s at {rate_hz} Hz is {frames} samples; expected at least 4 (window_s and rate_hz > 0)"
    )]
    Window {
        window_s: f64,
        rate_hz: f64,
        frames: usize,
    },
    #[error("no pairs to learn style '{0}' from")]
    NoPairs(String),
    #[error("pair '{action}' ({styled} / {neutral}): {error}")]
    Pair {
        action: String,
        styled: String,
        neutral: String,
        error: Box<LearnError>,
    },
    #[error("{source_name}: the clip has no body")]
    NoBody { source_name: String },
    #[error(
        "{source_name}: skeleton '{skeleton}' maps none of the Kinect v2 joints a model needs; give a joint map (joint_map in the pairs file, or --joint-map)"
    )]
    NoKinectJoints {
        source_name: String,
        skeleton: String,
    },
    #[error(
        "{source_name}: cannot measure the body size (needs hips, knees, ankles and neck mapped)"
    )]
    BodySize { source_name: String },
    #[error(transparent)]
    Track(#[from] TrackError),
    #[error(transparent)]
    Pose(#[from] PoseError),
    #[error(transparent)]
    Spectrum(#[from] SpectrumError),
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    JointMap(#[from] JointMapError),
    #[error("{source_name}: {message}")]
    PairsFile {
        source_name: String,
        message: String,
    },
}

/// Per axis (x, y, z) of one channel: the Welch amplitude per bin and the mean, metres.
pub type ChannelSpectra = [(Vec<f64>, f64); 3];

/// The spectra of one clip, per Kinect joint and axis, on the analysis window's bins.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSpectra {
    /// Where the clip came from.
    pub source: String,
    /// Per Kinect joint (SDK order), per axis: (Welch amplitude per bin, mean), metres.
    pub channels: [Option<ChannelSpectra>; KINECT_JOINT_COUNT],
    /// Class of the clip's motion.
    pub class: BodyClass,
    /// Lower-body energy fraction (see `style::analysis::classes`).
    pub lower_fraction: f64,
    /// Body size, metres.
    pub body_size_m: f64,
    /// Grid samples analysed.
    pub samples: usize,
    /// What engine v2 keeps of the clip.
    pub descriptor: ClipDescriptor,
}

/// Analyses the first body of `clip`.
pub fn analyze_clip(clip: &Clip, options: &LearnOptions) -> Result<ClipSpectra, LearnError> {
    let frames = options.checked_window_frames()?;
    let Some(&body_id) = clip.body_ids().first() else {
        return Err(LearnError::NoBody {
            source_name: clip.source.clone(),
        });
    };
    let tracks = LocalTracks::from_clip(clip, body_id, Some(options.rate_hz))?;
    let sk = &clip.skeleton;
    let mut welch = WelchAnalyzer::new(frames)?;
    let mut channels: [Option<ChannelSpectra>; KINECT_JOINT_COUNT] = Default::default();
    let mut any = false;
    let mut signal = vec![0.0; tracks.len];
    for k in KinectJoint::ALL {
        let Some(j) = sk.kinect_index(k) else {
            continue;
        };
        let mut axes: [(Vec<f64>, f64); 3] = Default::default();
        for axis in Axis::ALL {
            tracks.channel_into(j, axis.index(), &mut signal);
            let mut amp = vec![0.0; welch.bins()];
            welch.amplitude(&signal, &mut amp)?;
            let mean = signal.iter().sum::<f64>() / signal.len() as f64;
            axes[axis.index()] = (amp, mean);
        }
        channels[k.index()] = Some(axes);
        any = true;
    }
    if !any {
        return Err(LearnError::NoKinectJoints {
            source_name: clip.source.clone(),
            skeleton: sk.name().to_string(),
        });
    }
    let classification = tracks.classify(&options.thresholds);
    let bodies = clip
        .frames
        .iter()
        .filter_map(|f| f.bodies.iter().find(|b| b.id == body_id));
    let Some(size) = body_size_m(sk, bodies) else {
        return Err(LearnError::BodySize {
            source_name: clip.source.clone(),
        });
    };
    let pose = BodyPose::from_clip(clip, body_id)?;
    let deviations = Deviations::of(&pose);
    let descriptor = describe(
        &pose,
        &deviations,
        &clip.source,
        size,
        options.rate_hz,
        frames,
    )?;
    Ok(ClipSpectra {
        descriptor,
        source: clip.source.clone(),
        channels,
        class: classification
            .map(|c| c.class)
            .unwrap_or(BodyClass::WholeBody),
        lower_fraction: classification.map(|c| c.lower_fraction).unwrap_or(0.5),
        body_size_m: size,
        samples: tracks.len,
    })
}

/// One analysed pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSpectra {
    /// As recorded in the model's provenance.
    pub record: PairRecord,
    /// The styled clip's spectra.
    pub styled: ClipSpectra,
    /// The neutral clip's spectra.
    pub neutral: ClipSpectra,
}

/// Analyses a pair. `styled_name` and `neutral_name` are what the provenance records (paths
/// relative to the data folder). The pair is filed under the neutral clip's class.
pub fn analyze_pair(
    action: &str,
    styled: &ClipSpectra,
    neutral: &ClipSpectra,
    styled_name: &str,
    neutral_name: &str,
) -> PairSpectra {
    PairSpectra {
        record: PairRecord {
            action: action.to_string(),
            styled: styled_name.to_string(),
            neutral: neutral_name.to_string(),
            class: neutral.class,
            lower_fraction: neutral.lower_fraction,
        },
        styled: styled.clone(),
        neutral: neutral.clone(),
    }
}

/// Averages analysed pairs into a model. Joints are kept where every pair of a class has
/// them in both clips.
pub fn model_from_pairs(
    name: &str,
    description: &str,
    pairs: &[PairSpectra],
    options: &LearnOptions,
    mut provenance: Provenance,
) -> Result<StyleModel, LearnError> {
    if pairs.is_empty() {
        return Err(LearnError::NoPairs(name.to_string()));
    }
    let frames = options.checked_window_frames()?;
    let bins = frames / 2 + 1;
    let mut classes: [Option<ClassModel>; 3] = [None, None, None];
    for class in BodyClass::ALL {
        let members: Vec<&PairSpectra> = pairs.iter().filter(|p| p.record.class == class).collect();
        if members.is_empty() {
            continue;
        }
        let mut joints: [Option<JointModel>; KINECT_JOINT_COUNT] = Default::default();
        for k in KinectJoint::ALL {
            let both: Option<Vec<_>> = members
                .iter()
                .map(|p| {
                    Some((
                        p.styled.channels[k.index()].as_ref()?,
                        p.neutral.channels[k.index()].as_ref()?,
                    ))
                })
                .collect();
            let Some(both) = both else { continue };
            let count = both.len() as f64;
            let channel = |axis: usize| -> Result<ChannelModel, LearnError> {
                let mut c = ChannelModel {
                    delta: vec![0.0; bins],
                    neutral: vec![0.0; bins],
                    mean_offset_m: 0.0,
                    dc_magnitude_delta_m: 0.0,
                };
                for (s, r) in &both {
                    let ((sa, sm), (ra, rm)) = (&s[axis], &r[axis]);
                    if sa.len() != bins || ra.len() != bins {
                        return Err(SpectrumError::Length {
                            what: "pair spectrum (analysed with another window?)",
                            expected: bins,
                            found: sa.len().min(ra.len()),
                        }
                        .into());
                    }
                    for b in 0..bins {
                        c.delta[b] += (sa[b] - ra[b]) / count;
                        c.neutral[b] += ra[b] / count;
                    }
                    c.mean_offset_m += (sm - rm) / count;
                    c.dc_magnitude_delta_m += (sm.abs() - rm.abs()) / count;
                }
                Ok(c)
            };
            joints[k.index()] = Some(JointModel {
                x: channel(0)?,
                y: channel(1)?,
                z: channel(2)?,
            });
        }
        let mut actions: Vec<String> = members.iter().map(|p| p.record.action.clone()).collect();
        actions.dedup();
        classes[class.index()] = Some(ClassModel {
            pairs: members.len(),
            actions,
            joints,
        });
    }
    let sizes: Vec<f64> = pairs
        .iter()
        .flat_map(|p| [p.styled.body_size_m, p.neutral.body_size_m])
        .collect();
    let body_size = sizes.iter().sum::<f64>() / sizes.len() as f64;
    provenance.pairs = pairs.iter().map(|p| p.record.clone()).collect();
    let named = |d: &ClipDescriptor, name: &str| ClipDescriptor {
        clip: name.to_string(),
        ..d.clone()
    };
    let described: Vec<(ClipDescriptor, ClipDescriptor)> = pairs
        .iter()
        .map(|p| {
            (
                named(&p.styled.descriptor, &p.record.styled),
                named(&p.neutral.descriptor, &p.record.neutral),
            )
        })
        .collect();
    let rotations = RotationModel::from_pairs(
        pairs
            .iter()
            .zip(&described)
            .map(|(p, (s, n))| (p.record.action.as_str(), s, n)),
    );
    Ok(StyleModel {
        name: name.to_string(),
        description: description.to_string(),
        analysis: Analysis {
            window_s: frames as f64 / options.rate_hz,
            rate_hz: options.rate_hz,
            window_frames: frames,
            window: "hann".into(),
            overlap: 0.5,
        },
        frequencies_hz: (0..bins)
            .map(|k| k as f64 * options.rate_hz / frames as f64)
            .collect(),
        body_size_m: body_size,
        classes,
        rotations,
        provenance,
    })
}

// ---- pairs files ----------------------------------------------------------------

/// One pair of a pairs file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairEntry {
    /// The style the styled clip shows ("angry").
    pub style: String,
    /// The action both clips perform ("walk-left").
    pub action: String,
    /// The styled clip, relative to the data folder.
    pub styled: String,
    /// The neutral clip of the same action, relative to the data folder.
    pub neutral: String,
}

/// A pairs list (TOML):
///
/// ```toml
/// dataset = "My recordings"
/// licence = "CC BY 4.0"
/// credit = "Me"
/// joint_map = "bandai-namco"   # optional: a shipped map name or a .toml path
/// pairs = [
///   { style = "fear", action = "walk", styled = "walk_fear.bvh", neutral = "walk_neutral.bvh" },
/// ]
/// ```
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairsFile {
    /// The dataset's name (recorded in each model's provenance).
    #[serde(default)]
    pub dataset: String,
    /// Its licence.
    #[serde(default)]
    pub licence: String,
    /// Who to credit.
    #[serde(default)]
    pub credit: String,
    /// What to cite.
    #[serde(default)]
    pub citation: String,
    /// Terms of use.
    #[serde(default)]
    pub note: String,
    /// The command that makes the models from this file (recorded in provenance so that
    /// regenerating gives the same bytes wherever the output goes).
    #[serde(default)]
    pub command: String,
    /// Joint map for BVH clips (a shipped map's name or a path); default: detected.
    #[serde(default)]
    pub joint_map: Option<String>,
    /// One-line descriptions per style.
    #[serde(default)]
    pub descriptions: BTreeMap<String, String>,
    /// The pairs.
    pub pairs: Vec<PairEntry>,
}

impl PairsFile {
    /// Parses a pairs file; `source_name` (its path) is used in errors.
    pub fn parse(text: &str, source_name: &str) -> Result<PairsFile, LearnError> {
        let file: PairsFile = toml::from_str(text).map_err(|e| LearnError::PairsFile {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        if file.pairs.is_empty() {
            return Err(LearnError::PairsFile {
                source_name: source_name.to_string(),
                message:
                    "'pairs' is empty; expected at least one { style, action, styled, neutral }"
                        .into(),
            });
        }
        Ok(file)
    }

    /// Reads a pairs file.
    pub fn load(path: &Path) -> Result<PairsFile, LearnError> {
        let source_name = path.display().to_string();
        let text = crate::file_limits::read_small_text(path)
            .map_err(|e| FormatError::io(&source_name, e))?;
        Self::parse(&text, &source_name)
    }

    /// The styles named, sorted, each once.
    pub fn styles(&self) -> Vec<String> {
        let mut s: Vec<String> = self.pairs.iter().map(|p| p.style.clone()).collect();
        s.sort();
        s.dedup();
        s
    }

    /// How its clips are read: with the file's joint map, if it names one.
    pub fn read_options(&self) -> Result<ReadOptions, JointMapError> {
        Ok(ReadOptions {
            joint_map: match self.joint_map.as_deref() {
                Some(m) => Some(JointMap::by_name_or_path(m)?),
                None => None,
            },
            ..ReadOptions::default()
        })
    }

    /// The pair of `style` and `action`, if the file has one.
    pub fn entry(&self, style: &str, action: &str) -> Option<&PairEntry> {
        self.pairs
            .iter()
            .find(|p| p.style == style && p.action == action)
    }

    /// The actions recorded in every one of `styles`, sorted.
    pub fn actions_in_every(&self, styles: &[String]) -> Vec<String> {
        let mut actions: Vec<String> = self.pairs.iter().map(|p| p.action.clone()).collect();
        actions.sort();
        actions.dedup();
        actions.retain(|a| styles.iter().all(|s| self.entry(s, a).is_some()));
        actions
    }

    /// The provenance every model from this file carries (pairs filled in by
    /// [`model_from_pairs`]).
    pub fn provenance(&self) -> Provenance {
        Provenance {
            dataset: self.dataset.clone(),
            licence: self.licence.clone(),
            credit: self.credit.clone(),
            citation: self.citation.clone(),
            note: self.note.clone(),
            command: self.command.clone(),
            pairs: Vec::new(),
        }
    }
}

/// Loads and analyses clips by path, each once.
pub struct ClipAnalyses {
    data_dir: PathBuf,
    read: ReadOptions,
    options: LearnOptions,
    cache: BTreeMap<String, ClipSpectra>,
}

impl ClipAnalyses {
    /// Clips are named relative to `data_dir`; `joint_map` (a shipped name or a path)
    /// applies to BVH files.
    pub fn new(
        data_dir: &Path,
        joint_map: Option<&str>,
        options: &LearnOptions,
    ) -> Result<ClipAnalyses, LearnError> {
        let joint_map = match joint_map {
            Some(m) => Some(JointMap::by_name_or_path(m)?),
            None => None,
        };
        Ok(ClipAnalyses {
            data_dir: data_dir.to_path_buf(),
            read: ReadOptions {
                joint_map,
                ..ReadOptions::default()
            },
            options: options.clone(),
            cache: BTreeMap::new(),
        })
    }

    /// The analysis of clip `name` (relative to the data folder).
    pub fn get(&mut self, name: &str) -> Result<&ClipSpectra, LearnError> {
        if !self.cache.contains_key(name) {
            let path = self.data_dir.join(name);
            let (mut clip, _) = read_clip(&path, &self.read)?;
            // An absurd sample is held as the live stage holds it, not learned.
            crate::skeleton::outliers::hold_outliers(&mut clip);
            let spectra = analyze_clip(&clip, &self.options)?;
            self.cache.insert(name.to_string(), spectra);
        }
        // Inserted just above when absent.
        self.cache
            .get(name)
            .ok_or_else(|| LearnError::NoPairs(name.to_string()))
    }

    /// Analyses every pair of `entries`.
    pub fn pairs(&mut self, entries: &[&PairEntry]) -> Result<Vec<PairSpectra>, LearnError> {
        let mut out = Vec::with_capacity(entries.len());
        for e in entries {
            let wrap = |error: LearnError| LearnError::Pair {
                action: e.action.clone(),
                styled: e.styled.clone(),
                neutral: e.neutral.clone(),
                error: Box::new(error),
            };
            let styled = self.get(&e.styled).map_err(wrap)?.clone();
            let neutral = self.get(&e.neutral).map_err(wrap)?;
            out.push(analyze_pair(
                &e.action, &styled, neutral, &e.styled, &e.neutral,
            ));
        }
        Ok(out)
    }
}

/// The model of `style` learned from its pairs in `pairs` other than those of the
/// actions in `without` (leave-one-action-out and the new-performer protocol), named
/// with `description`.
pub fn model_without(
    analyses: &mut ClipAnalyses,
    pairs: &PairsFile,
    style: &str,
    without: &[String],
    description: &str,
    options: &LearnOptions,
) -> Result<StyleModel, LearnError> {
    let training: Vec<&PairEntry> = pairs
        .pairs
        .iter()
        .filter(|p| p.style == style && !without.contains(&p.action))
        .collect();
    let spectra = analyses.pairs(&training)?;
    model_from_pairs(style, description, &spectra, options, pairs.provenance())
}

/// Learns every style of a pairs file from clips under `data_dir`, sorted by name.
pub fn learn_pairs_file(
    file: &PairsFile,
    data_dir: &Path,
    styles: &[String],
    options: &LearnOptions,
) -> Result<Vec<StyleModel>, LearnError> {
    learn_pairs_file_with_progress(file, data_dir, styles, options, &mut |_, _| {})
}

/// [`learn_pairs_file`], calling `progress(styles done, styles)` after each style.
pub fn learn_pairs_file_with_progress(
    file: &PairsFile,
    data_dir: &Path,
    styles: &[String],
    options: &LearnOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<StyleModel>, LearnError> {
    let mut analyses = ClipAnalyses::new(data_dir, file.joint_map.as_deref(), options)?;
    let mut models = Vec::with_capacity(styles.len());
    for style in styles {
        let entries: Vec<&PairEntry> = file.pairs.iter().filter(|p| &p.style == style).collect();
        if entries.is_empty() {
            return Err(LearnError::NoPairs(style.clone()));
        }
        let pairs = analyses.pairs(&entries)?;
        let description = file.descriptions.get(style).cloned().unwrap_or_else(|| {
            format!(
                "'{style}' learned from {} pairs of {}",
                pairs.len(),
                if file.dataset.is_empty() {
                    "the user's clips"
                } else {
                    &file.dataset
                }
            )
        });
        models.push(model_from_pairs(
            style,
            &description,
            &pairs,
            options,
            file.provenance(),
        )?);
        progress(models.len(), styles.len());
    }
    Ok(models)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Joint, Skeleton};
    use glam::DVec3;
    use std::f64::consts::PI;

    /// A Kinect body standing at 2 m, the left hand swinging sideways at `hz` with
    /// amplitude `amp`, `frames` frames at 30 fps.
    pub(super) fn swing_clip(frames: usize, hz: f64, amp: f64, hand_height: f64) -> Clip {
        let sk = Skeleton::kinect_v2_arc();
        let base: Vec<DVec3> = KinectJoint::ALL
            .iter()
            .map(|k| {
                use KinectJoint::*;
                let (x, y) = match k {
                    SpineBase => (0.0, 1.0),
                    SpineMid => (0.0, 1.3),
                    SpineShoulder => (0.0, 1.5),
                    Neck => (0.0, 1.6),
                    Head => (0.0, 1.75),
                    HipLeft => (-0.1, 0.95),
                    KneeLeft => (-0.1, 0.5),
                    AnkleLeft => (-0.1, 0.1),
                    FootLeft => (-0.1, 0.05),
                    HipRight => (0.1, 0.95),
                    KneeRight => (0.1, 0.5),
                    AnkleRight => (0.1, 0.1),
                    FootRight => (0.1, 0.05),
                    _ if k.part() == crate::skeleton::BodyPart::ArmLeft => (-0.3, hand_height),
                    _ => (0.3, 1.2),
                };
                DVec3::new(x, y, 2.0)
            })
            .collect();
        let frames: Vec<(i64, Vec<Joint>)> = (0..frames)
            .map(|i| {
                let t = i as f64 / 30.0;
                let mut joints: Vec<Joint> = base.iter().map(|p| Joint::tracked(*p)).collect();
                joints[KinectJoint::HandLeft.index()].position.x += amp * (2.0 * PI * hz * t).sin();
                ((t * 1e6).round() as i64, joints)
            })
            .collect();
        Clip::single_body(sk, 30.0, 1, format!("swing {hz} Hz x{amp}"), frames)
    }

    #[test]
    fn a_pair_differing_in_one_amplitude_learns_that_difference() {
        let o = LearnOptions::default();
        let styled = analyze_clip(&swing_clip(150, 1.5, 0.2, 1.0), &o).unwrap();
        let neutral = analyze_clip(&swing_clip(90, 1.5, 0.05, 1.1), &o).unwrap();
        let pair = analyze_pair("swing", &styled, &neutral, "s.bvh", "n.bvh");
        let m = model_from_pairs(
            "test",
            "t",
            &[pair.clone(), pair],
            &o,
            Provenance::default(),
        )
        .unwrap();
        assert_eq!(m.analysis.window_frames, 60);
        assert_eq!(m.frequencies_hz.len(), 31);
        assert!((m.frequencies_hz[3] - 1.5).abs() < 1e-12);
        let class = m.available_classes()[0];
        let c = m.channel(class, KinectJoint::HandLeft, Axis::X).unwrap();
        assert!((c.delta[3] - 0.15).abs() < 1e-9, "{}", c.delta[3]);
        assert!((c.neutral[3] - 0.05).abs() < 1e-9);
        let y = m.channel(class, KinectJoint::HandLeft, Axis::Y).unwrap();
        assert!((y.mean_offset_m + 0.1).abs() < 1e-9, "{}", y.mean_offset_m);
        assert!(y.delta.iter().all(|d| d.abs() < 1e-12));
        assert_eq!(m.provenance.pairs.len(), 2);
        assert!(
            (m.body_size_m - (0.85 + 0.6)).abs() < 1e-9,
            "{}",
            m.body_size_m
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        let o = LearnOptions {
            window_s: 0.05,
            ..LearnOptions::default()
        };
        assert!(matches!(
            analyze_clip(&swing_clip(60, 1.0, 0.1, 1.0), &o),
            Err(LearnError::Window { .. })
        ));
        let o = LearnOptions::default();
        assert!(matches!(
            model_from_pairs("x", "", &[], &o, Provenance::default()),
            Err(LearnError::NoPairs(_))
        ));
        let mut one = swing_clip(1, 1.0, 0.1, 1.0);
        assert!(matches!(
            analyze_clip(&one, &o),
            Err(LearnError::Track(TrackError::TooShort { .. }))
        ));
        one.frames.clear();
        assert!(matches!(
            analyze_clip(&one, &o),
            Err(LearnError::NoBody { .. })
        ));
        let e = PairsFile::parse("pairs = []", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.toml") && e.contains("empty"), "{e}");
        let e = PairsFile::parse("pairs = [{ style = \"a\" }]", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml") && e.contains("action"), "{e}");
    }
}
