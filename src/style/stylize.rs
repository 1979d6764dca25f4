//! One entry point for every transfer mode: engine v2 (`style::v2`) or the
//! positional transfer (`style::positional::transfer`), for the commands and evaluations that run
//! several modes on the same clip.

use crate::skeleton::Clip;
use crate::style::model::StyleModel;
use crate::style::positional::transfer::{
    TransferError, TransferMode, TransferOptions, stylize_clip,
};
use crate::style::stream::{StreamError, StreamOptions, stream_clip_with_model};
use crate::style::v2::pose::PoseError;
use crate::style::v2::transfer::{self as v2, V2Error, V2Options};

/// Why a clip could not be stylized, in either engine.
#[derive(Debug, thiserror::Error)]
pub enum StylizeError {
    #[error(transparent)]
    Positions(#[from] TransferError),
    #[error(transparent)]
    V2(#[from] V2Error),
    #[error(transparent)]
    Stream(#[from] StreamError),
}

impl From<PoseError> for StylizeError {
    fn from(e: PoseError) -> StylizeError {
        StylizeError::V2(e.into())
    }
}

/// A stylized clip and a short account of what was used: the body-part class of the
/// positional modes, the chosen actions of engine v2.
#[derive(Debug, Clone)]
pub struct Stylized {
    pub clip: Clip,
    /// "whole-body", or "walk-left, walk-right".
    pub used: String,
    pub warnings: Vec<String>,
}

/// Stylizes `clip` with `model` in `mode`: engine v2 with `v2_options` (its intensity
/// taken from `positional.intensity`), the positional transfer with `positional` (its
/// mode set to `mode`).
pub fn stylize(
    clip: &Clip,
    model: &StyleModel,
    mode: TransferMode,
    positional: &TransferOptions,
    v2_options: &V2Options,
) -> Result<Stylized, StylizeError> {
    if mode == TransferMode::V2 {
        let options = V2Options {
            intensity: positional.intensity,
            ..v2_options.clone()
        };
        let (clip, bodies, warnings) = v2::stylize_clip(clip, model, &options)?;
        let used = bodies
            .first()
            .map(|b| b.chosen_actions().join(", "))
            .unwrap_or_default();
        return Ok(Stylized {
            clip,
            used,
            warnings,
        });
    }
    let options = TransferOptions {
        mode,
        ..positional.clone()
    };
    let (clip, report) = stylize_clip(clip, model, &options)?;
    Ok(Stylized {
        clip,
        used: report
            .bodies
            .first()
            .map(|b| b.class.name().to_string())
            .unwrap_or_default(),
        warnings: report.warnings,
    })
}

/// [`stylize`], or with `live` the clip streamed through the live stage frame by frame
/// as `moodcast stream` would (pairs chosen live; `stream`'s mode, intensity, `pairs_k`
/// and class set from `mode`, `positional` and `v2_options`): the one way the
/// evaluations run a mode offline or live. Live, `used` is empty.
pub fn stylize_run(
    clip: &Clip,
    model: &StyleModel,
    mode: TransferMode,
    live: bool,
    positional: &TransferOptions,
    v2_options: &V2Options,
    stream: &StreamOptions,
) -> Result<Stylized, StylizeError> {
    if !live {
        return stylize(clip, model, mode, positional, v2_options);
    }
    let stream = StreamOptions {
        mode,
        intensity: positional.intensity,
        pairs_k: v2_options.pairs_k,
        class: positional.class,
        ..stream.clone()
    };
    Ok(Stylized {
        clip: stream_clip_with_model(clip, &stream, model)?,
        used: String::new(),
        warnings: Vec::new(),
    })
}
