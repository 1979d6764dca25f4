//! One body of a clip in the body-local frame, resampled onto a uniform time grid: the
//! form in which offline work (transfer, learning, classification) sees motion.
//!
//! Real recordings are not uniformly sampled (the Kinect drops frames, leaving 66 ms
//! gaps), but a DFT needs uniform samples. [`LocalTracks`] interpolates the body-local
//! positions linearly onto `t0 + i/rate` and keeps each source frame's own body frame and
//! exact local positions, so that a displacement computed on the grid can be brought back
//! to every source frame ([`LocalTracks::displacement_at`]).

use crate::skeleton::{BodyFrame, Clip, KinectJoint, Skeleton};
use glam::DVec3;
use std::sync::Arc;

pub use crate::skeleton::MAX_TOTAL_GAP_S;

/// Why a clip cannot be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// No frame holds this body.
    #[error("{source_name}: no frame holds body {body_id}")]
    NoBody { source_name: String, body_id: u32 },
    /// Fewer than two frames.
    #[error("{source_name}: body {body_id} is in {frames} frame(s); a spectrum needs at least 2")]
    TooShort {
        source_name: String,
        body_id: u32,
        frames: usize,
    },
    /// A joint position is NaN or infinite.
    #[error(
        "{source_name}: frame {frame} (t = {time_s:.3} s), body {body_id}: joint '{joint}' is not finite ({value}); expected a position in metres"
    )]
    NonFinite {
        source_name: String,
        frame: usize,
        time_s: f64,
        body_id: u32,
        joint: String,
        value: String,
    },
    /// The frames' times span far more samples than there are frames (a gap of hours, a
    /// wrong timestamp): resampling them would take memory out of proportion to the input.
    #[error("{source_name}: body {body_id}: {detail}")]
    Gap {
        source_name: String,
        body_id: u32,
        /// Which frames, how far apart, how many samples that makes.
        detail: String,
    },
    /// The body has fewer joints than the skeleton.
    #[error(
        "{source_name}: frame {frame}, body {body_id}: {found} joints, the skeleton '{skeleton}' has {expected}"
    )]
    JointCount {
        source_name: String,
        frame: usize,
        body_id: u32,
        found: usize,
        expected: usize,
        skeleton: String,
    },
    /// The skeleton maps no hips onto Kinect joints (a BVH without a joint map).
    #[error(
        "{source_name}: skeleton '{skeleton}' maps no HipLeft/HipRight onto Kinect v2 joints, so it has no body-local frame; give a joint map (--joint-map)"
    )]
    NoHips {
        source_name: String,
        skeleton: String,
    },
    /// The hips are degenerate in a frame.
    #[error(
        "{source_name}: frame {frame} (t = {time_s:.3} s), body {body_id}: the hips are on top of each other; no heading"
    )]
    NoBodyFrame {
        source_name: String,
        frame: usize,
        time_s: f64,
        body_id: u32,
    },
    /// Times do not increase.
    #[error(
        "{source_name}: frame {frame}: time {time_us} µs does not come after the previous frame's {previous_us} µs"
    )]
    TimeOrder {
        source_name: String,
        frame: usize,
        time_us: i64,
        previous_us: i64,
    },
    /// The sample rate is not a positive number.
    #[error("{source_name}: sample rate {rate_hz} Hz; expected a rate > 0")]
    Rate { source_name: String, rate_hz: f64 },
}

/// One body of a clip, body-local, on a uniform grid.
#[derive(Debug, Clone)]
pub struct LocalTracks {
    /// The clip's skeleton.
    pub skeleton: Arc<Skeleton>,
    /// The body.
    pub body_id: u32,
    /// Grid rate, Hz.
    pub rate_hz: f64,
    /// Time of grid sample 0 (the body's first frame), µs.
    pub t0_us: i64,
    /// Grid samples.
    pub len: usize,
    /// Grid positions, body-local metres: `positions[t * joints + j]`.
    pub positions: Vec<DVec3>,
    /// Per grid sample, the pelvis in body-local coordinates (0, height, 0), metres.
    pub pelvis: Vec<DVec3>,
    /// The source frames holding the body, in order: (frame index, body index).
    pub source: Vec<(usize, usize)>,
    /// Per source frame, its time (µs) and body frame.
    pub source_frames: Vec<(i64, BodyFrame)>,
    /// Per skeleton joint: true when the tracker tracked it (not only inferred or lost
    /// it) in at least [`MIN_TRACKED_FRACTION`] of the body's frames. The classes
    /// ([`LocalTracks::classify`]) leave the others out: a seated performer's legs that
    /// Kinect only guesses are noise, not motion.
    pub tracked: Vec<bool>,
}

/// Fraction of a body's frames in which a joint must be tracked for its motion to
/// count in the body-part class (0.5: Kinect tracks `Rec01_joints`' legs in 2–10 % of
/// its frames, every joint of the gestures in 80 % or more).
pub const MIN_TRACKED_FRACTION: f64 = 0.5;

impl LocalTracks {
    /// Tracks of body `body_id` of `clip` on a grid at `rate_hz` (default: the clip's
    /// rate, or the rate estimated from its timestamps).
    pub fn from_clip(
        clip: &Clip,
        body_id: u32,
        rate_hz: Option<f64>,
    ) -> Result<LocalTracks, TrackError> {
        let source_name = clip.source.clone();
        let sk = &clip.skeleton;
        if !sk.has_body_frame() {
            return Err(TrackError::NoHips {
                source_name,
                skeleton: sk.name().to_string(),
            });
        }
        let source = body_frames(clip, body_id)?;
        let LocalPoses {
            source_frames,
            local,
        } = local_poses(clip, &source, body_id)?;
        let rate = match rate_hz {
            Some(r) => r,
            None if clip.rate_hz.is_finite() && clip.rate_hz > 0.0 => clip.rate_hz,
            None => Clip::estimate_rate(&clip.frames).unwrap_or(f64::NAN),
        };
        if !(rate.is_finite() && rate > 0.0) {
            return Err(TrackError::Rate {
                source_name,
                rate_hz: rate,
            });
        }
        let t0 = source_frames[0].0;
        let t_last = source_frames[source_frames.len() - 1].0;
        let duration_s = (t_last - t0) as f64 * 1e-6;
        if let Some(detail) = clip.gap_problem(body_id, rate) {
            return Err(TrackError::Gap {
                source_name,
                body_id,
                detail,
            });
        }
        let samples = (duration_s * rate + 1e-3).floor() + 1.0;
        let len = (samples as usize).max(2);
        let (positions, pelvis) = resample(sk, &source_frames, &local, t0, len, rate);
        let tracked = tracked_joints(clip, &source);
        Ok(LocalTracks {
            skeleton: sk.clone(),
            body_id,
            rate_hz: rate,
            t0_us: t0,
            len,
            positions,
            pelvis,
            source,
            source_frames,
            tracked,
        })
    }

    /// Joints per sample.
    pub fn joints(&self) -> usize {
        self.skeleton.len()
    }

    /// Body-local position of joint `j` at grid sample `t`, metres.
    pub fn at(&self, t: usize, j: usize) -> DVec3 {
        self.positions[t * self.joints() + j]
    }

    /// Copies joint `j`'s coordinate on `axis` (0 = x, 1 = y, 2 = z) into `out`
    /// (`len` values).
    pub fn channel_into(&self, j: usize, axis: usize, out: &mut [f64]) {
        let joints = self.joints();
        for (t, o) in out.iter_mut().enumerate().take(self.len) {
            *o = self.positions[t * joints + j][axis];
        }
    }

    /// Joint `j`'s coordinate on `axis` over the grid.
    pub fn channel(&self, j: usize, axis: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.len];
        self.channel_into(j, axis, &mut out);
        out
    }

    /// The grid displacement `grid[t * joints + j]` linearly interpolated at source frame
    /// `s` (an index into [`LocalTracks::source`]), for joint `j`.
    pub fn displacement_at(&self, grid: &[DVec3], s: usize, j: usize) -> DVec3 {
        let joints = self.joints();
        let t_us = self.source_frames[s].0;
        let x = (t_us - self.t0_us) as f64 * 1e-6 * self.rate_hz;
        let i = x.floor().max(0.0) as usize;
        if i + 1 >= self.len {
            return grid[(self.len - 1) * joints + j];
        }
        let w = x - i as f64;
        // Within 1 µs of a grid sample (timestamps are whole µs): take it exactly.
        let snap = 1e-6 * self.rate_hz;
        if w < snap {
            grid[i * joints + j]
        } else if w > 1.0 - snap {
            grid[(i + 1) * joints + j]
        } else {
            grid[i * joints + j].lerp(grid[(i + 1) * joints + j], w)
        }
    }

    /// Classifies the motion as upper-, lower- or whole-body (see `style::analysis::classes`), from
    /// the joints the tracker tracked ([`LocalTracks::tracked`]).
    pub fn classify(
        &self,
        t: &crate::style::analysis::classes::ClassThresholds,
    ) -> Option<crate::style::analysis::classes::Classification> {
        let joints = self.joints();
        crate::style::analysis::classes::classify_samples(
            self.len,
            |k, axis, i| {
                let j = self
                    .skeleton
                    .kinect_index(k)
                    .filter(|&j| self.tracked.get(j).copied().unwrap_or(true))?;
                Some((self.positions[i * joints + j] - self.pelvis[i])[axis])
            },
            t,
        )
    }
}

/// Per joint of `clip`'s skeleton: tracked in at least [`MIN_TRACKED_FRACTION`] of the
/// `source` frames (frame index, body index).
fn tracked_joints(clip: &Clip, source: &[(usize, usize)]) -> Vec<bool> {
    let mut counts = vec![0usize; clip.skeleton.len()];
    for &(fi, bi) in source {
        for (c, j) in counts.iter_mut().zip(&clip.frames[fi].bodies[bi].joints) {
            *c += usize::from(j.state == crate::skeleton::TrackingState::Tracked);
        }
    }
    let need = MIN_TRACKED_FRACTION * source.len() as f64;
    counts.into_iter().map(|c| c as f64 >= need).collect()
}

/// The frames of `clip` holding body `body_id`, in order: (frame index, body index); an
/// error when there are fewer than 2.
fn body_frames(clip: &Clip, body_id: u32) -> Result<Vec<(usize, usize)>, TrackError> {
    let source_name = clip.source.clone();
    let mut source = Vec::new();
    for (fi, f) in clip.frames.iter().enumerate() {
        if let Some(bi) = f.bodies.iter().position(|b| b.id == body_id) {
            source.push((fi, bi));
        }
    }
    if source.is_empty() {
        return Err(TrackError::NoBody {
            source_name,
            body_id,
        });
    }
    if source.len() < 2 {
        return Err(TrackError::TooShort {
            source_name,
            body_id,
            frames: source.len(),
        });
    }
    Ok(source)
}

/// What [`local_poses`] finds in the source frames of a body.
struct LocalPoses {
    /// Per source frame, its time (µs) and body frame.
    source_frames: Vec<(i64, BodyFrame)>,
    /// Per source frame, the body's joints in its body frame, metres.
    local: Vec<DVec3>,
}

/// Per frame of `source` (see [`body_frames`]): its time (µs) and body frame, and the
/// body's joints in that body frame (metres, `joints` per frame); an error for a body
/// of the wrong joint count, a non-finite position, a time that does not increase or
/// hips on top of each other.
fn local_poses(
    clip: &Clip,
    source: &[(usize, usize)],
    body_id: u32,
) -> Result<LocalPoses, TrackError> {
    let source_name = clip.source.clone();
    let sk = &clip.skeleton;
    let joints = sk.len();
    let mut source_frames = Vec::with_capacity(source.len());
    let mut local = Vec::with_capacity(source.len() * joints);
    let mut previous: Option<i64> = None;
    for &(fi, bi) in source {
        let f = &clip.frames[fi];
        let body = &f.bodies[bi];
        if body.joints.len() != joints {
            return Err(TrackError::JointCount {
                source_name,
                frame: fi,
                body_id,
                found: body.joints.len(),
                expected: joints,
                skeleton: sk.name().to_string(),
            });
        }
        if let Some((j, jt)) = body
            .joints
            .iter()
            .enumerate()
            .find(|(_, j)| !j.position.is_finite())
        {
            return Err(TrackError::NonFinite {
                source_name,
                frame: fi,
                time_s: f.time_s(),
                body_id,
                joint: sk.joints()[j].name.clone(),
                value: format!("{:?}", jt.position.to_array()),
            });
        }
        if let Some(p) = previous
            && f.time_us <= p
        {
            return Err(TrackError::TimeOrder {
                source_name,
                frame: fi,
                time_us: f.time_us,
                previous_us: p,
            });
        }
        previous = Some(f.time_us);
        let Some(frame) = BodyFrame::from_body(sk, body) else {
            return Err(TrackError::NoBodyFrame {
                source_name,
                frame: fi,
                time_s: f.time_s(),
                body_id,
            });
        };
        source_frames.push((f.time_us, frame));
        let t = frame.transform();
        local.extend(body.joints.iter().map(|j| t.to_local(j.position)));
    }
    Ok(LocalPoses {
        source_frames,
        local,
    })
}

/// The body-local poses `local` (at the times of `source_frames`) resampled on `len`
/// grid samples at `rate` Hz from `t0` µs, linearly (exactly a source pose within 1 µs
/// of it): the positions (metres, `sk.len()` per sample) and the pelvis of each sample
/// as (0, height, 0).
fn resample(
    sk: &Skeleton,
    source_frames: &[(i64, BodyFrame)],
    local: &[DVec3],
    t0: i64,
    len: usize,
    rate: f64,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let joints = sk.len();
    let pelvis_index = sk.kinect_index(KinectJoint::SpineBase);
    let mut positions = Vec::with_capacity(len * joints);
    let mut pelvis = Vec::with_capacity(len);
    let mut s = 0usize;
    for i in 0..len {
        let t_us = t0 as f64 + i as f64 * 1e6 / rate;
        while s + 2 < source_frames.len() && (source_frames[s + 1].0 as f64) <= t_us {
            s += 1;
        }
        let (ta, tb) = (source_frames[s].0 as f64, source_frames[s + 1].0 as f64);
        // Within 1 µs of a source frame (timestamps are whole µs): take it exactly.
        let w = ((t_us - ta) / (tb - ta)).clamp(0.0, 1.0);
        let w = if (t_us - ta).abs() < 1.0 {
            0.0
        } else if (t_us - tb).abs() < 1.0 {
            1.0
        } else {
            w
        };
        let a = &local[s * joints..(s + 1) * joints];
        let b = &local[(s + 1) * joints..(s + 2) * joints];
        let start = positions.len();
        positions.extend(a.iter().zip(b).map(|(pa, pb)| {
            if w == 0.0 {
                *pa
            } else if w == 1.0 {
                *pb
            } else {
                pa.lerp(*pb, w)
            }
        }));
        let p = match pelvis_index {
            Some(pi) => positions[start + pi],
            None => {
                let row = &positions[start..];
                let hip = |k| sk.kinect_index(k).map(|i| row[i]).unwrap_or(DVec3::ZERO);
                (hip(KinectJoint::HipLeft) + hip(KinectJoint::HipRight)) * 0.5
            }
        };
        pelvis.push(DVec3::new(0.0, p.y, 0.0));
    }
    (positions, pelvis)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    fn clip(times_us: &[i64]) -> Clip {
        let sk = Skeleton::kinect_v2_arc();
        let frames: Vec<(i64, Vec<Joint>)> = times_us
            .iter()
            .map(|&t| {
                let mut joints = vec![Joint::tracked(DVec3::new(0.0, 1.0, 2.0)); 25];
                joints[KinectJoint::HipLeft.index()].position = DVec3::new(-0.1, 1.0, 2.0);
                joints[KinectJoint::HipRight.index()].position = DVec3::new(0.1, 1.0, 2.0);
                joints[KinectJoint::HandLeft.index()].position =
                    DVec3::new(-0.5, 1.0 + t as f64 * 1e-6, 2.0);
                (t, joints)
            })
            .collect();
        Clip::single_body(sk, 30.0, 7, "test", frames)
    }

    #[test]
    fn uneven_frames_are_interpolated_onto_the_grid() {
        // A dropped frame at 66 ms: the grid still has a sample there, interpolated.
        let c = clip(&[0, 33_333, 100_000, 133_333]);
        let t = LocalTracks::from_clip(&c, 7, None).unwrap();
        assert_eq!(t.len, 5);
        let hand = KinectJoint::HandLeft.index();
        for i in 0..5 {
            let expect = 1.0 + i as f64 / 30.0;
            assert!(
                (t.at(i, hand).y - expect).abs() < 2e-6,
                "{i}: {}",
                t.at(i, hand).y
            );
        }
        assert_eq!(t.pelvis[0], DVec3::new(0.0, 1.0, 0.0));
        let grid = vec![DVec3::ONE; t.len * 25];
        assert_eq!(t.displacement_at(&grid, 2, hand), DVec3::ONE);
    }

    #[test]
    fn short_non_finite_and_unordered_clips_are_errors() {
        let c = clip(&[0]);
        assert!(matches!(
            LocalTracks::from_clip(&c, 7, None),
            Err(TrackError::TooShort { frames: 1, .. })
        ));
        assert!(matches!(
            LocalTracks::from_clip(&c, 8, None),
            Err(TrackError::NoBody { .. })
        ));
        let mut c = clip(&[0, 33_333, 66_666]);
        c.frames[1].bodies[0].joints[3].position.y = f64::NAN;
        let e = LocalTracks::from_clip(&c, 7, None).unwrap_err().to_string();
        assert!(
            e.contains("frame 1") && e.contains("'Head'") && e.contains("not finite"),
            "{e}"
        );
        let c = clip(&[0, 33_333, 33_333]);
        assert!(matches!(
            LocalTracks::from_clip(&c, 7, None),
            Err(TrackError::TimeOrder { frame: 2, .. })
        ));
        let c = clip(&[0, 33_333]);
        assert!(matches!(
            LocalTracks::from_clip(&c, 7, Some(0.0)),
            Err(TrackError::Rate { .. })
        ));
    }
}
