//! Styles made ready for the streaming stage: each model is resampled ONCE onto the bins
//! of the stage's window (per class, with the class fallbacks resolved) and laid out as
//! flat per-channel tables, so that a style switch while streaming is a pointer swap.
//!
//! A [`StyleLibrary`] is shared between the stage and the control threads (OSC port,
//! keyboard): a control thread prepares a style it was asked for (file I/O, parsing and
//! resampling happen there, off the process thread) before it passes the name on, and
//! the stage then only looks the name up.

use crate::skeleton::KinectJoint;
use crate::style::analysis::classes::BodyClass;
use crate::style::model::{Axis, ModelError, StyleModel};
use crate::style::positional::transfer::{DEFAULT_RATIO_EPSILON_M, style_ratio};
use crate::style::v2::live::prepared::LiveStyle;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// The name that means "no style".
pub const NEUTRAL: &str = "neutral";

/// One class of a style on the stage's bins, channel-major: `delta[c * bins + k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassTable {
    /// The class whose pairs these are (after the fallbacks).
    pub class: BodyClass,
    /// `R^s − R^r` per channel and bin, metres (0 where the model has no data).
    pub delta: Vec<f64>,
    /// `ln((max(0, R^r + δ) + ε) / (R^r + ε))` per channel and bin (the ratio mode).
    pub log_ratio: Vec<f64>,
    /// Signed posture offset per channel, metres.
    pub mean_offset_m: Vec<f64>,
    /// `|mean^s| − |mean^r|` per channel, metres (the thesis mode's DC).
    pub dc_magnitude_delta_m: Vec<f64>,
}

/// A style ready for the stage.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedStyle {
    /// The style's name, made once so that tagging a frame allocates nothing.
    pub name: Arc<str>,
    /// Mean body size of the training actors, metres.
    pub body_size_m: f64,
    /// Per wanted class (index [`BodyClass::index`]), the table to use (the model's own
    /// class, or its fallback).
    pub classes: [Arc<ClassTable>; 3],
    /// Per stage channel: whether the model has data for it.
    pub has_channel: Vec<bool>,
    /// The model's engine v2 data on the live v2 stage's segments (`None`: the model has
    /// none, or the stage does not run engine v2).
    pub v2: Option<Arc<LiveStyle>>,
}

/// What the library prepares styles for: the stage's channels and bins.
#[derive(Debug, Clone, PartialEq)]
pub struct LibrarySpec {
    /// The channels, in the stage's order: (Kinect joint, axis).
    pub channels: Vec<(KinectJoint, Axis)>,
    /// Transform length, samples.
    pub fft_len: usize,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// The live engine v2 stage's styled segments (empty: the stage is positional).
    pub v2_segments: Vec<KinectJoint>,
}

impl LibrarySpec {
    /// Bins per channel, `fft_len/2 + 1`.
    pub fn bins(&self) -> usize {
        self.fft_len / 2 + 1
    }
}

/// Prepared styles by the name they were asked for; cheap to clone (shared).
#[derive(Debug, Clone)]
pub struct StyleLibrary {
    spec: Arc<LibrarySpec>,
    styles: Arc<Mutex<HashMap<String, Arc<PreparedStyle>>>>,
}

impl StyleLibrary {
    /// An empty library for `spec`.
    pub fn new(spec: LibrarySpec) -> StyleLibrary {
        StyleLibrary {
            spec: Arc::new(spec),
            styles: Arc::new(Mutex::new(HashMap::new())),
        }
    }

    /// What the styles are prepared for.
    pub fn spec(&self) -> &LibrarySpec {
        &self.spec
    }

    /// The prepared style asked for as `name`, if it is ready (never loads).
    pub fn get(&self, name: &str) -> Option<Arc<PreparedStyle>> {
        self.styles.lock().ok()?.get(name).cloned()
    }

    /// The style `name_or_path` (a shipped name or a model file), loading and preparing
    /// it when it is not ready yet. `neutral` is not a style: it gives `Ok(None)`.
    pub fn prepare(&self, name_or_path: &str) -> Result<Option<Arc<PreparedStyle>>, ModelError> {
        if name_or_path == NEUTRAL {
            return Ok(None);
        }
        if let Some(s) = self.get(name_or_path) {
            return Ok(Some(s));
        }
        let model = StyleModel::resolve(name_or_path)?;
        self.insert(name_or_path, &model).map(Some)
    }

    /// Prepares `model` and files it under `key` (replacing what was there).
    pub fn insert(&self, key: &str, model: &StyleModel) -> Result<Arc<PreparedStyle>, ModelError> {
        let prepared = Arc::new(prepare_model(model, &self.spec)?);
        if let Ok(mut styles) = self.styles.lock() {
            styles.insert(key.to_string(), prepared.clone());
        }
        Ok(prepared)
    }
}

/// Resamples every class of `model` onto the bins of `spec` and lays it out per channel.
pub fn prepare_model(model: &StyleModel, spec: &LibrarySpec) -> Result<PreparedStyle, ModelError> {
    let bins = spec.bins();
    let channels = spec.channels.len();
    let mut own: [Option<Arc<ClassTable>>; 3] = [None, None, None];
    let mut has_channel = vec![false; channels];
    for class in model.available_classes() {
        let resampled = model.resample(class, spec.fft_len, spec.rate_hz)?;
        let mut t = ClassTable {
            class,
            delta: vec![0.0; channels * bins],
            log_ratio: vec![0.0; channels * bins],
            mean_offset_m: vec![0.0; channels],
            dc_magnitude_delta_m: vec![0.0; channels],
        };
        for (c, &(joint, axis)) in spec.channels.iter().enumerate() {
            let Some(ch) = resampled.channel(joint, axis) else {
                continue;
            };
            has_channel[c] = true;
            let row = c * bins..(c + 1) * bins;
            t.delta[row.clone()].copy_from_slice(&ch.delta);
            for ((lr, d), r) in t.log_ratio[row].iter_mut().zip(&ch.delta).zip(&ch.neutral) {
                *lr = style_ratio(*r, *d, DEFAULT_RATIO_EPSILON_M).ln();
            }
            t.mean_offset_m[c] = ch.mean_offset_m;
            t.dc_magnitude_delta_m[c] = ch.dc_magnitude_delta_m;
        }
        own[class.index()] = Some(Arc::new(t));
    }
    let pick = |wanted: BodyClass| -> Result<Arc<ClassTable>, ModelError> {
        wanted
            .fallbacks()
            .into_iter()
            .find_map(|c| own[c.index()].clone())
            .ok_or_else(|| ModelError::NoClasses {
                model: model.name.clone(),
            })
    };
    Ok(PreparedStyle {
        name: Arc::from(model.name.as_str()),
        body_size_m: model.body_size_m,
        classes: [
            pick(BodyClass::UpperBody)?,
            pick(BodyClass::LowerBody)?,
            pick(BodyClass::WholeBody)?,
        ],
        has_channel,
        v2: (!spec.v2_segments.is_empty())
            .then(|| LiveStyle::of(model, &spec.v2_segments).map(Arc::new))
            .flatten(),
    })
}
