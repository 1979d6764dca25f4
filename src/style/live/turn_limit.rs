//! How fast a style may change a bone's direction: the styled output of a body may turn
//! each bone at most [`MAX_STYLE_TURN_RAD_S`] beyond the input's own turn of it. A style
//! may make a wave sharper, higher or slacker, but when its change of a bone jumps (a
//! pair chosen anew, an arm kept by IK whose elbow swings round, a limb whose bend turns
//! over as it straightens) the avatar would snap where the performer did not.
//!
//! Per bone (a joint and its parent) the style's change is the rotation `D` taking the
//! input's bone direction onto the styled one. `D` may change by at most the step a
//! frame allows; a faster change is slerped toward, and the bone placed from its
//! (already limited) parent with the input's direction turned by the limited `D` and the
//! styled bone's length. So the styled bone turns at most the input's own turn plus the
//! step (the triangle inequality), and every joint below moves with its parent. Nothing
//! is allocated per frame.

use crate::skeleton::Joint;
use glam::{DQuat, DVec3};

/// Fastest change of the style's turn of a bone, radians per second (300°/s: 10° a frame
/// at 30 Hz; the style's own dynamics, gains on a 2 Hz wave, stay below 250°/s).
pub const MAX_STYLE_TURN_RAD_S: f64 = 300.0 * std::f64::consts::PI / 180.0;

/// One body's style turns of the last output frame.
#[derive(Debug, Clone)]
pub struct TurnLimit {
    /// Per joint: the style's turn of the bone from its parent (identity: none).
    last: Vec<DQuat>,
    /// The output's joint positions as placed, metres.
    placed: Vec<DVec3>,
    /// Whether any bone's turn in `last` is not the identity.
    turning: bool,
}

impl TurnLimit {
    /// No style turn yet, for bodies of `joints` joints.
    pub fn new(joints: usize) -> TurnLimit {
        TurnLimit {
            last: vec![DQuat::IDENTITY; joints],
            placed: vec![DVec3::ZERO; joints],
            turning: false,
        }
    }

    /// Forgets the last frame: the body starts as its input.
    pub fn reset(&mut self) {
        self.last.fill(DQuat::IDENTITY);
        self.turning = false;
    }

    /// Limits `out` (the styled joints) against `input` (the same sample unstyled), with
    /// `order` parent first and `parent` per joint, the style's turns changing at most
    /// `max_step_rad` since the last call. Returns the bones limited.
    pub fn apply(
        &mut self,
        order: &[usize],
        parent: impl Fn(usize) -> Option<usize>,
        input: &[Joint],
        out: &mut [Joint],
        max_step_rad: f64,
    ) -> usize {
        let styled = input
            .iter()
            .zip(out.iter())
            .any(|(a, b)| a.position != b.position);
        if !styled && !self.turning {
            return 0;
        }
        let mut limited = 0;
        let mut turning = false;
        for &j in order {
            let Some(p) = parent(j) else {
                self.placed[j] = out[j].position;
                continue;
            };
            let bone_in = input[j].position - input[p].position;
            let bone_out = out[j].position - out[p].position;
            let length = bone_out.length();
            let (Some(dir_in), Some(dir_out)) = (bone_in.try_normalize(), bone_out.try_normalize())
            else {
                self.placed[j] = self.placed[p] + bone_out;
                continue;
            };
            let mut turn = DQuat::from_rotation_arc(dir_in, dir_out);
            let change = self.last[j].angle_between(turn);
            if change > max_step_rad {
                turn = self.last[j].slerp(turn, max_step_rad / change).normalize();
                limited += 1;
            }
            turning |= turn.angle_between(DQuat::IDENTITY) > 1e-9;
            self.last[j] = turn;
            self.placed[j] = self.placed[p] + turn * dir_in * length;
        }
        for &j in order {
            if self.placed[j].is_finite() {
                out[j].position = self.placed[j];
            }
        }
        self.turning = turning;
        limited
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::TrackingState;

    fn chain(points: &[DVec3]) -> Vec<Joint> {
        points
            .iter()
            .map(|&p| Joint {
                position: p,
                state: TrackingState::Tracked,
                ..Joint::default()
            })
            .collect()
    }

    fn parent(j: usize) -> Option<usize> {
        j.checked_sub(1)
    }

    #[test]
    fn a_style_that_jumps_is_spread_over_frames_and_the_chain_keeps_its_lengths() {
        let input = chain(&[DVec3::ZERO, DVec3::X, DVec3::X * 2.0]);
        // The style bends the second bone up by 90° at once.
        let styled = chain(&[DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0)]);
        let mut limit = TurnLimit::new(3);
        let step = 12f64.to_radians();
        let order = [0, 1, 2];
        let mut last_dir = DVec3::X;
        for frame in 0..10 {
            let mut out = styled.clone();
            let n = limit.apply(&order, parent, &input, &mut out, step);
            let dir = out[2].position - out[1].position;
            assert!((dir.length() - 1.0).abs() < 1e-9, "frame {frame}");
            assert!(dir.angle_between(last_dir) <= step + 1e-9, "frame {frame}");
            assert_eq!(n, usize::from(frame < 7), "frame {frame}");
            last_dir = dir;
        }
        assert!(last_dir.angle_between(DVec3::Y) < 1e-9, "it gets there");
    }

    #[test]
    fn unstyled_output_is_left_alone_and_a_style_switched_off_fades_out() {
        let input = chain(&[DVec3::ZERO, DVec3::X, DVec3::X * 2.0]);
        let mut limit = TurnLimit::new(3);
        let mut out = input.clone();
        assert_eq!(limit.apply(&[0, 1, 2], parent, &input, &mut out, 0.1), 0);
        assert_eq!(out[2].position, input[2].position);
        // Styled for a while, then off: the bone comes back over frames.
        let styled = chain(&[DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0)]);
        for _ in 0..20 {
            let mut out = styled.clone();
            limit.apply(&[0, 1, 2], parent, &input, &mut out, 0.1);
        }
        let mut out = input.clone();
        limit.apply(&[0, 1, 2], parent, &input, &mut out, 0.1);
        let dir = out[2].position - out[1].position;
        let back = dir.angle_between(DVec3::X);
        assert!(
            (back - (std::f64::consts::FRAC_PI_2 - 0.1)).abs() < 1e-9,
            "{back}"
        );
    }

    #[test]
    fn a_moving_input_keeps_its_own_turn_under_a_steady_style() {
        // The input's bone turns 40° a frame; a steady style (a fixed 30° bend) adds
        // nothing to it and is never limited.
        let mut limit = TurnLimit::new(2);
        for frame in 0..14 {
            let a = (40.0 * frame as f64).to_radians();
            let dir = DVec3::new(a.cos(), a.sin(), 0.0);
            let input = chain(&[DVec3::ZERO, dir]);
            let bent = DQuat::from_rotation_z(30f64.to_radians()) * dir;
            let mut out = chain(&[DVec3::ZERO, bent]);
            let n = limit.apply(&[0, 1], parent, &input, &mut out, 0.2);
            // The first frames fade the style in (30° at 11.5° a frame).
            if frame >= 3 {
                assert_eq!(n, 0, "frame {frame}");
                assert!(out[1].position.distance(bent) < 1e-9);
            }
        }
    }
}
