//! The one camera every panel of a preview shares: a heading, a scale in pixels per
//! metre, and a vertical mapping, so that differences between clips show as differences
//! in the picture.
//!
//! - Front view: the camera faces the performer (the first clip's mean heading, taken from
//!   the hips); the performer's left is on screen right, as when facing a person.
//! - Side view: the camera looks at the performer's right side; forward is screen right.
//!
//! By default the camera follows each panel's pelvis horizontally, smoothed over
//! [`FOLLOW_WINDOW_S`] so that it tracks the travel but not the pelvis' sway within a
//! step (the ground's distance ticks scroll to show travel); a fixed camera frames the
//! whole trajectory instead.

use super::RenderError;
use super::canvas::Area;
use crate::skeleton::{Body, BodyFrame, BodyPart, Clip, Joint, Skeleton, TrackingState};
use glam::DVec3;

/// Which way the camera looks at the performer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum View {
    /// Facing the performer.
    Front,
    /// At the performer's right side, forward to screen right.
    Side,
}

impl View {
    /// The name drawn on the panel ("front", "side").
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
        }
    }
}

/// A joint worth drawing and fitting: seen (tracked or inferred) with a finite position.
pub fn drawable(joint: &Joint) -> bool {
    joint.state != TrackingState::NotTracked && joint.position.is_finite()
}

/// Which joints of `skeleton` a preview shows: all but placeholder roots — a root that
/// stands for no Kinect joint in a skeleton that maps others (a BVH `joint_Root` that
/// stays at the world origin while the hips carry the motion).
pub fn shown_joints(skeleton: &Skeleton) -> Vec<bool> {
    let mapped_any = skeleton.joints().iter().any(|j| j.kinect.is_some());
    skeleton
        .joints()
        .iter()
        .map(|j| !(mapped_any && j.parent.is_none() && j.kinect.is_none()))
        .collect()
}

/// The lowest point of the legs over the whole clip (world Y, metres): where the ground
/// line goes. Falls back to the lowest joint when the skeleton has no leg joints.
pub fn ground_level(clip: &Clip) -> Option<f64> {
    let sk = &clip.skeleton;
    let is_leg = |i: usize| matches!(sk.part(i), BodyPart::LegLeft | BodyPart::LegRight);
    let shown = shown_joints(sk);
    let has_legs = (0..sk.len()).any(is_leg);
    let mut low = f64::INFINITY;
    for f in &clip.frames {
        for b in &f.bodies {
            for (i, j) in b.joints.iter().enumerate().take(sk.len()) {
                if shown[i] && drawable(j) && (!has_legs || is_leg(i)) {
                    low = low.min(j.position.y);
                }
            }
        }
    }
    low.is_finite().then_some(low)
}

/// The point a following camera keeps centred: the pelvis, else the first drawable joint.
pub fn anchor(skeleton: &Skeleton, body: &Body) -> Option<DVec3> {
    BodyFrame::pelvis(skeleton, body).or_else(|| {
        let shown = shown_joints(skeleton);
        body.joints
            .iter()
            .zip(shown)
            .find(|(j, s)| *s && drawable(j))
            .map(|(j, _)| j.position)
    })
}

/// The following camera's centre is the mean anchor position over this long a window
/// centred on the frame, seconds.
pub const FOLLOW_WINDOW_S: f64 = 1.0;

/// The horizontal screen coordinate (m) a following camera centres on, per frame of
/// `clip` in `view`: the first body's anchor, averaged over [`FOLLOW_WINDOW_S`] (frames
/// without an anchor take the nearest earlier one; before any, the first one seen; 0
/// when no frame has one).
pub fn follow_track(clip: &Clip, camera: &Camera, view: View) -> Vec<f64> {
    let raw: Vec<Option<f64>> = clip
        .frames
        .iter()
        .map(|f| {
            f.bodies
                .first()
                .and_then(|b| anchor(&clip.skeleton, b))
                .map(|a| camera.project(view, a).0)
        })
        .collect();
    let first = raw.iter().flatten().next().copied().unwrap_or(0.0);
    let mut held = Vec::with_capacity(raw.len());
    let mut last = first;
    for r in &raw {
        if let Some(u) = r {
            last = *u;
        }
        held.push(last);
    }
    // Prefix sums for the windowed mean.
    let mut prefix = Vec::with_capacity(held.len() + 1);
    prefix.push(0.0);
    for u in &held {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + u);
    }
    let half_us = (FOLLOW_WINDOW_S * 0.5e6) as i64;
    let times: Vec<i64> = clip.frames.iter().map(|f| f.time_us).collect();
    (0..held.len())
        .map(|i| {
            let lo = times
                .partition_point(|&t| t < times[i].saturating_sub(half_us))
                .min(i);
            let hi = times
                .partition_point(|&t| t <= times[i].saturating_add(half_us))
                .max(i + 1);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// The shared camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Heading of the performer the front view faces (rotation about world Y, radians;
    /// as [`BodyFrame::yaw`]).
    pub yaw: f64,
    /// Pixels per metre.
    pub scale: f64,
    /// World height (m) drawn at the bottom margin of the figure area: the lowest ground.
    pub floor_y: f64,
    /// Keep each panel's pelvis centred horizontally.
    pub follow: bool,
    /// Fixed camera: the horizontal screen coordinate (m) drawn at the area's centre.
    pub centre_u: f64,
}

/// Fraction of the figure area's height left free below the ground line.
const BOTTOM_MARGIN: f64 = 0.04;
/// Fraction of the figure area's height left free above the highest point.
const TOP_MARGIN: f64 = 0.05;
/// Fraction of the figure area's width left free at each side.
const SIDE_MARGIN: f64 = 0.05;

impl Camera {
    /// Horizontal screen coordinate (m, screen right positive) and depth (m, larger is
    /// farther from the camera) of world point `p` in `view`.
    pub fn project(&self, view: View, p: DVec3) -> (f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        // World -> camera-local: rotate by -yaw about Y.
        let x = c * p.x - s * p.z;
        let z = s * p.x + c * p.z;
        match view {
            View::Front => (-x, z),
            View::Side => (-z, -x),
        }
    }

    /// Pixel position of screen coordinates (`u` horizontal, `y` world height, m) in
    /// `area`, with `follow_u` the horizontal screen coordinate (m) of the followed anchor
    /// (ignored by a fixed camera).
    pub fn screen(&self, area: Area, u: f64, y: f64, follow_u: f64) -> (f32, f32) {
        let centre = if self.follow { follow_u } else { self.centre_u };
        let px = area.x as f64 + area.w as f64 * 0.5 + (u - centre) * self.scale;
        let bottom = area.bottom() as f64 - area.h as f64 * BOTTOM_MARGIN;
        let py = bottom - (y - self.floor_y) * self.scale;
        (px as f32, py as f32)
    }

    /// The camera that shows every frame of every clip in `views` inside an `area_w` ×
    /// `area_h` pixel figure area at one common scale, with what fitting it measured. The
    /// heading is the first clip's mean heading (0, the world's axes, when its hips are
    /// not available).
    pub fn fit(
        clips: &[&Clip],
        views: &[View],
        area_w: u32,
        area_h: u32,
        follow: bool,
    ) -> Result<FittedCamera, RenderError> {
        let first = clips.first().ok_or(RenderError::NoPanels)?;
        let yaw = mean_heading(first).unwrap_or(0.0);
        let mut cam = Camera {
            yaw,
            scale: 1.0,
            floor_y: 0.0,
            follow,
            centre_u: 0.0,
        };
        let (mut half_w, mut u_lo, mut u_hi) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
        let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut grounds = Vec::with_capacity(clips.len());
        let mut follow_tracks = Vec::with_capacity(clips.len() * views.len());
        for clip in clips {
            if clip.frames.is_empty() {
                return Err(RenderError::EmptyClip(clip.source.clone()));
            }
            let ground =
                ground_level(clip).ok_or_else(|| RenderError::NoPositions(clip.source.clone()))?;
            y_lo = y_lo.min(ground);
            grounds.push(ground);
            let sk = &clip.skeleton;
            let shown = shown_joints(sk);
            let tracks: Vec<Vec<f64>> =
                views.iter().map(|&v| follow_track(clip, &cam, v)).collect();
            for (fi, f) in clip.frames.iter().enumerate() {
                let Some(body) = f.bodies.first() else {
                    continue;
                };
                for (vi, &view) in views.iter().enumerate() {
                    let ua = tracks[vi][fi];
                    let seen = body
                        .joints
                        .iter()
                        .zip(&shown)
                        .filter(|(j, s)| **s && drawable(j));
                    for (j, _) in seen {
                        let (u, _) = cam.project(view, j.position);
                        half_w = half_w.max((u - ua).abs());
                        u_lo = u_lo.min(u);
                        u_hi = u_hi.max(u);
                        y_hi = y_hi.max(j.position.y);
                    }
                }
            }
            follow_tracks.extend(tracks);
        }
        if !(y_hi.is_finite() && y_lo.is_finite()) {
            return Err(RenderError::NoPositions(first.source.clone()));
        }
        let height = (y_hi - y_lo).max(0.3);
        let half = if follow { half_w } else { 0.5 * (u_hi - u_lo) };
        let half = half.max(0.2 * height).max(0.1);
        let usable_h = area_h as f64 * (1.0 - BOTTOM_MARGIN - TOP_MARGIN);
        let usable_w = area_w as f64 * (1.0 - 2.0 * SIDE_MARGIN);
        cam.scale = (usable_h / height).min(usable_w / (2.0 * half));
        cam.floor_y = y_lo;
        cam.centre_u = 0.5 * (u_lo + u_hi);
        Ok(FittedCamera {
            camera: cam,
            grounds,
            follow_tracks,
        })
    }
}

/// What [`Camera::fit`] returns: the camera, and what fitting it measured.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedCamera {
    pub camera: Camera,
    /// Per clip, its [`ground_level`].
    pub grounds: Vec<f64>,
    /// Per clip and view (clip-major), its [`follow_track`].
    pub follow_tracks: Vec<Vec<f64>>,
}

/// The circular mean of a clip's heading (first body of each frame), radians.
pub fn mean_heading(clip: &Clip) -> Option<f64> {
    let (mut s, mut c, mut n) = (0.0, 0.0, 0usize);
    for f in &clip.frames {
        if let Some(bf) = f
            .bodies
            .first()
            .and_then(|b| BodyFrame::from_body(&clip.skeleton, b))
        {
            s += bf.yaw.sin();
            c += bf.yaw.cos();
            n += 1;
        }
    }
    (n > 0 && (s * s + c * c) > 1e-12).then(|| s.atan2(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_put_the_left_side_and_forward_where_documented() {
        let cam = Camera {
            yaw: 0.0,
            scale: 100.0,
            floor_y: 0.0,
            follow: false,
            centre_u: 0.0,
        };
        // Facing the sensor (yaw 0), the performer's left (-X) is screen right, and
        // forward (-Z) is screen right in the side view; the left side is farther there.
        let left = DVec3::new(-0.2, 1.0, 0.0);
        assert!(cam.project(View::Front, left).0 > 0.0);
        let forward = DVec3::new(0.0, 1.0, -0.3);
        assert!(cam.project(View::Side, forward).0 > 0.0);
        assert!(cam.project(View::Side, left).1 > cam.project(View::Side, -left).1);
        // Turned a quarter (facing world -X), the same holds in the performer's frame.
        let turned = Camera {
            yaw: std::f64::consts::FRAC_PI_2,
            ..cam
        };
        let bf = BodyFrame {
            origin: DVec3::ZERO,
            yaw: turned.yaw,
        };
        let left_w = bf.to_world(DVec3::new(-0.2, 1.0, 0.0));
        assert!(turned.project(View::Front, left_w).0 > 0.19);
        let area = Area::new(0.0, 0.0, 200.0, 100.0);
        let (x, y) = cam.screen(area, 0.0, 0.0, 5.0);
        assert_eq!((x, y), (100.0, 96.0));
    }
}
