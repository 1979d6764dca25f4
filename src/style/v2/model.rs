//! What a style model keeps for engine v2 (model version 2, the `rotations` section):
//! per training action, a descriptor of its neutral clip and of each styled clip of it.
//! Nothing is averaged at learning time: the transfer picks the actions most like its
//! input and combines only their pairs (DESIGN.md "Pairs like the input"), so one model
//! serves a walk and a wave.

use crate::skeleton::KinectJoint;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One clip as engine v2 sees it (see `rotations::analysis`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipDescriptor {
    /// The clip (path relative to the data folder).
    pub clip: String,
    /// Frames of the body.
    pub frames: usize,
    /// The rate the spectra were taken at, Hz.
    pub rate_hz: f64,
    /// Stride frequency, Hz; `None` when the feet do not alternate.
    pub cadence_hz: Option<f64>,
    /// Mean horizontal pelvis speed, m/s.
    pub speed_m_s: f64,
    /// Body size (legs plus pelvis to neck), metres.
    pub body_size_m: f64,
    /// Mean pelvis height, metres.
    pub pelvis_height_m: f64,
    /// Per segment (Kinect joint name): its mean orientation in the body frame, a
    /// rotation vector, radians.
    pub posture: BTreeMap<String, [f64; 3]>,
    /// Per segment: Welch amplitude spectra of its deviation on the body's X, Y and Z
    /// axes, radians, one value per model frequency.
    pub spectra: BTreeMap<String, [Vec<f64>; 3]>,
    /// Welch amplitude spectrum of the pelvis height, metres.
    pub height_spectrum: Vec<f64>,
}

/// One training action: its neutral clip and the styled clips paired with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionData {
    /// The action ("walk-left").
    pub action: String,
    /// The neutral clip.
    pub neutral: ClipDescriptor,
    /// The styled clips, each paired with `neutral`.
    pub styled: Vec<ClipDescriptor>,
}

/// The engine v2 part of a model.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationModel {
    /// Per action, in the order the pairs were learned.
    pub actions: Vec<ActionData>,
}

impl ClipDescriptor {
    /// The same descriptor with `f` applied to every number (rounding for the file).
    pub fn map_numbers(&self, f: &impl Fn(f64) -> f64) -> ClipDescriptor {
        ClipDescriptor {
            clip: self.clip.clone(),
            frames: self.frames,
            rate_hz: f(self.rate_hz),
            cadence_hz: self.cadence_hz.map(f),
            speed_m_s: f(self.speed_m_s),
            body_size_m: f(self.body_size_m),
            pelvis_height_m: f(self.pelvis_height_m),
            posture: self
                .posture
                .iter()
                .map(|(k, v)| (k.clone(), v.map(f)))
                .collect(),
            spectra: self
                .spectra
                .iter()
                .map(|(k, axes)| {
                    (
                        k.clone(),
                        axes.clone().map(|a| a.into_iter().map(f).collect()),
                    )
                })
                .collect(),
            height_spectrum: self.height_spectrum.iter().copied().map(f).collect(),
        }
    }

    /// Checks names, lengths and values; `at` names the place in the file.
    pub fn validate(&self, at: &str, bins: usize) -> Result<(), String> {
        let finite = |v: f64, what: &str| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("{at}.{what}: {v} is not a finite number"))
            }
        };
        finite(self.rate_hz, "rate_hz")?;
        finite(self.speed_m_s, "speed_m_s")?;
        finite(self.body_size_m, "body_size_m")?;
        finite(self.pelvis_height_m, "pelvis_height_m")?;
        if let Some(c) = self.cadence_hz
            && !(c.is_finite() && c > 0.0)
        {
            return Err(format!("{at}.cadence_hz: {c}, expected Hz > 0 or null"));
        }
        for (name, v) in &self.posture {
            if KinectJoint::from_name(name).is_none() {
                return Err(format!(
                    "{at}.posture: '{name}' is not a Kinect v2 joint name"
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(format!("{at}.posture.{name}: non-finite value"));
            }
        }
        for (name, axes) in &self.spectra {
            if KinectJoint::from_name(name).is_none() {
                return Err(format!(
                    "{at}.spectra: '{name}' is not a Kinect v2 joint name"
                ));
            }
            for (a, v) in axes.iter().enumerate() {
                if v.len() != bins {
                    return Err(format!(
                        "{at}.spectra.{name}[{a}]: {} values, expected {bins} (one per frequency)",
                        v.len()
                    ));
                }
                if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(format!(
                        "{at}.spectra.{name}[{a}]: expected finite amplitudes >= 0"
                    ));
                }
            }
        }
        if self.height_spectrum.len() != bins {
            return Err(format!(
                "{at}.height_spectrum: {} values, expected {bins}",
                self.height_spectrum.len()
            ));
        }
        Ok(())
    }
}

impl RotationModel {
    /// Groups pairs `(action, styled, neutral)` by action, in order of first appearance.
    /// An action's neutral clip is the one of its first pair.
    pub fn from_pairs<'a>(
        pairs: impl IntoIterator<Item = (&'a str, &'a ClipDescriptor, &'a ClipDescriptor)>,
    ) -> RotationModel {
        let mut actions: Vec<ActionData> = Vec::new();
        for (action, styled, neutral) in pairs {
            match actions.iter_mut().find(|a| a.action == action) {
                Some(a) => a.styled.push(styled.clone()),
                None => actions.push(ActionData {
                    action: action.to_string(),
                    neutral: neutral.clone(),
                    styled: vec![styled.clone()],
                }),
            }
        }
        RotationModel { actions }
    }

    /// The same model with `f` applied to every number.
    pub fn map_numbers(&self, f: &impl Fn(f64) -> f64) -> RotationModel {
        RotationModel {
            actions: self
                .actions
                .iter()
                .map(|a| ActionData {
                    action: a.action.clone(),
                    neutral: a.neutral.map_numbers(f),
                    styled: a.styled.iter().map(|d| d.map_numbers(f)).collect(),
                })
                .collect(),
        }
    }

    /// Checks every descriptor against the model's `bins` frequencies.
    pub fn validate(&self, bins: usize) -> Result<(), String> {
        for (i, a) in self.actions.iter().enumerate() {
            a.neutral.validate(
                &format!("rotations.actions[{i}] ('{}').neutral", a.action),
                bins,
            )?;
            for (j, d) in a.styled.iter().enumerate() {
                d.validate(
                    &format!("rotations.actions[{i}] ('{}').styled[{j}]", a.action),
                    bins,
                )?;
            }
        }
        Ok(())
    }

    /// The model without these actions (leave-one-action-out evaluation).
    pub fn without(&self, excluded: &[String]) -> RotationModel {
        RotationModel {
            actions: self
                .actions
                .iter()
                .filter(|a| !excluded.contains(&a.action))
                .cloned()
                .collect(),
        }
    }
}
