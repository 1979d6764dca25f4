//! What every body slot of the stage shares: the skeleton, the positional channels (joint
//! and axis of the body-local frame) the slots keep rings of, the window and delay, and
//! the engine's own shared layout.

use crate::skeleton::{KinectJoint, Skeleton};
use crate::style::live::derive::Derivations;
use crate::style::live::engine::BodyEngine;
use crate::style::model::Axis;
use crate::style::positional::transfer::is_root_trajectory;

/// How long a body's class detection remembers, seconds: the time constant of the running
/// mean of its windows' motion energies.
pub const CLASS_MEMORY_S: f64 = 10.0;

/// Samples between class detections: a quarter window.
pub(crate) fn classify_every(n: usize) -> usize {
    (n / 4).max(1)
}

/// One channel: a skeleton joint's coordinate on one axis of the body-local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelRef {
    /// Joint index in the skeleton.
    pub joint: usize,
    /// The joint's Kinect v2 twin (what the model knows it as).
    pub kinect: KinectJoint,
    /// The axis.
    pub axis: Axis,
}

/// What the stage knows about the skeleton and the window, shared by every slot; `E` is
/// the engine the slots carry.
pub struct Layout<E: BodyEngine> {
    pub skeleton: std::sync::Arc<Skeleton>,
    /// The channels, in the order of the library's tables.
    pub channels: Vec<ChannelRef>,
    /// Channel of (Kinect joint, axis): `kinect_channel[k * 3 + axis]`.
    pub kinect_channel: Vec<Option<usize>>,
    /// Window length, samples.
    pub n: usize,
    /// Bins of the analysis transform.
    pub bins: usize,
    /// Algorithmic delay, samples.
    pub d: usize,
    /// Class detections a body's running energy mean spans ([`CLASS_MEMORY_S`]).
    pub class_memory_evaluations: f64,
    /// Skeleton joints in parent-first order.
    pub order: Vec<usize>,
    pub spine_base: Option<usize>,
    pub hip_left: Option<usize>,
    pub hip_right: Option<usize>,
    /// Stand-ins for the joints a source does not track ([`crate::style::live::derive`]).
    pub derivations: Derivations,
    /// The engines' shared layout when the stage runs one (engine v2; then `channels` is
    /// empty: the positional rings are not kept).
    pub engine: Option<std::sync::Arc<E::Layout>>,
}

impl<E: BodyEngine> Layout<E> {
    /// The layout of `skeleton` for windows of `n` samples and a delay of `d`.
    pub fn new(
        skeleton: std::sync::Arc<Skeleton>,
        n: usize,
        d: usize,
        rate_hz: f64,
        bins: usize,
    ) -> Layout<E> {
        let mut channels = Vec::new();
        let mut kinect_channel = vec![None; crate::skeleton::KINECT_JOINT_COUNT * 3];
        for j in 0..skeleton.len() {
            let Some(k) = skeleton.joints()[j].kinect else {
                continue;
            };
            for axis in Axis::ALL {
                if is_root_trajectory(k, axis) {
                    continue;
                }
                kinect_channel[k.index() * 3 + axis.index()] = Some(channels.len());
                channels.push(ChannelRef {
                    joint: j,
                    kinect: k,
                    axis,
                });
            }
        }
        Layout {
            order: skeleton.order().to_vec(),
            spine_base: skeleton.kinect_index(KinectJoint::SpineBase),
            hip_left: skeleton.kinect_index(KinectJoint::HipLeft),
            hip_right: skeleton.kinect_index(KinectJoint::HipRight),
            derivations: Derivations::of(&skeleton),
            skeleton,
            channels,
            kinect_channel,
            n,
            bins,
            d,
            class_memory_evaluations: (CLASS_MEMORY_S * rate_hz / classify_every(n) as f64)
                .max(1.0),
            engine: None,
        }
    }

    /// Joints per body.
    pub fn joints(&self) -> usize {
        self.skeleton.len()
    }
}
