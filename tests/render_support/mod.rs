//! Synthetic Kinect v2 clips with known poses for the render tests and benchmark: a
//! T-pose facing the sensor, and a walk cycle in place. Positions in metres, world space
//! (X to the sensor's left, Y up, Z away from the sensor).
#![allow(dead_code)]

use glam::DVec3;
use moodcast::skeleton::{Body, Clip, Frame, Joint, KinectJoint, Skeleton, StyleTag};
use std::sync::Arc;

/// The performer stands this far from the sensor, metres.
pub const DEPTH_M: f64 = 2.5;

/// Joint positions of a standing performer facing the sensor with the arms held
/// sideways at shoulder height (a T-pose), pelvis at `pelvis`.
pub fn t_pose(pelvis: DVec3) -> Vec<DVec3> {
    use KinectJoint::*;
    let mut p = vec![DVec3::ZERO; 25];
    // Facing the sensor, the performer's left is -X.
    let at = |x: f64, y: f64, z: f64| pelvis + DVec3::new(x, y - 0.95, z);
    p[SpineBase.index()] = at(0.0, 0.95, 0.0);
    p[SpineMid.index()] = at(0.0, 1.2, 0.0);
    p[SpineShoulder.index()] = at(0.0, 1.42, 0.0);
    p[Neck.index()] = at(0.0, 1.5, 0.0);
    p[Head.index()] = at(0.0, 1.65, 0.0);
    for (side, s, e, w, h, tip, thumb) in [
        (
            -1.0,
            ShoulderLeft,
            ElbowLeft,
            WristLeft,
            HandLeft,
            HandTipLeft,
            ThumbLeft,
        ),
        (
            1.0,
            ShoulderRight,
            ElbowRight,
            WristRight,
            HandRight,
            HandTipRight,
            ThumbRight,
        ),
    ] {
        p[s.index()] = at(side * 0.18, 1.42, 0.0);
        p[e.index()] = at(side * 0.46, 1.42, 0.0);
        p[w.index()] = at(side * 0.72, 1.42, 0.0);
        p[h.index()] = at(side * 0.78, 1.42, 0.0);
        p[tip.index()] = at(side * 0.84, 1.42, 0.0);
        p[thumb.index()] = at(side * 0.76, 1.45, -0.03);
    }
    for (side, hip, knee, ankle, foot) in [
        (-1.0, HipLeft, KneeLeft, AnkleLeft, FootLeft),
        (1.0, HipRight, KneeRight, AnkleRight, FootRight),
    ] {
        p[hip.index()] = at(side * 0.09, 0.92, 0.0);
        p[knee.index()] = at(side * 0.09, 0.5, 0.0);
        p[ankle.index()] = at(side * 0.09, 0.08, 0.0);
        p[foot.index()] = at(side * 0.09, 0.03, -0.1);
    }
    p
}

/// A walk in place at `cadence_hz` steps cycles per second: legs and arms swing in the
/// sagittal plane, the pelvis bobs, at time `t` seconds.
pub fn walk_pose(t: f64, cadence_hz: f64, arm_swing: f64) -> Vec<DVec3> {
    use KinectJoint::*;
    let phase = std::f64::consts::TAU * cadence_hz * t;
    let bob = 0.02 * (2.0 * phase).cos();
    let pelvis = DVec3::new(0.0, 0.95 + bob, DEPTH_M);
    let mut p = t_pose(pelvis);
    // Arms hang down and swing; legs swing. Forward is -Z.
    let limb = |root: DVec3, angle: f64, len: f64| {
        root + DVec3::new(0.0, -len * angle.cos(), -len * angle.sin())
    };
    for (side, s, e, w, h, tip, thumb, sign) in [
        (
            -1.0,
            ShoulderLeft,
            ElbowLeft,
            WristLeft,
            HandLeft,
            HandTipLeft,
            ThumbLeft,
            1.0,
        ),
        (
            1.0,
            ShoulderRight,
            ElbowRight,
            WristRight,
            HandRight,
            HandTipRight,
            ThumbRight,
            -1.0,
        ),
    ] {
        let sh = pelvis + DVec3::new(side * 0.18, 0.47, 0.0);
        let a = sign * arm_swing * phase.sin();
        p[s.index()] = sh;
        p[e.index()] = limb(sh, a, 0.28);
        p[w.index()] = limb(sh, a * 1.3, 0.54);
        p[h.index()] = limb(sh, a * 1.3, 0.60);
        p[tip.index()] = limb(sh, a * 1.3, 0.66);
        p[thumb.index()] = limb(sh, a * 1.3, 0.62) + DVec3::new(0.0, 0.0, -0.02);
    }
    for (side, hip, knee, ankle, foot, sign) in [
        (-1.0, HipLeft, KneeLeft, AnkleLeft, FootLeft, -1.0),
        (1.0, HipRight, KneeRight, AnkleRight, FootRight, 1.0),
    ] {
        let hp = pelvis + DVec3::new(side * 0.09, -0.03, 0.0);
        let a = sign * 0.35 * phase.sin();
        let knee_p = limb(hp, a, 0.42);
        let bend = a - 0.3 * (1.0 + (phase * sign).cos());
        let ankle_p = limb(knee_p, bend, 0.42);
        p[hip.index()] = hp;
        p[knee.index()] = knee_p;
        p[ankle.index()] = ankle_p;
        p[foot.index()] = ankle_p + DVec3::new(0.0, -0.05, -0.1);
    }
    p
}

/// A frame with one body (id 0) at `positions`, all joints tracked.
pub fn frame(i: usize, rate_hz: f64, positions: &[DVec3]) -> Frame {
    Frame {
        time_us: (i as f64 * 1e6 / rate_hz).round() as i64,
        seq: i as u64,
        bodies: vec![Body {
            id: 0,
            joints: positions.iter().map(|&p| Joint::tracked(p)).collect(),
        }],
        captured: None,
        style: StyleTag::default(),
    }
}

/// A clip of `n` frames at `rate_hz` from `pose(t)`.
pub fn clip_of(source: &str, n: usize, rate_hz: f64, pose: impl Fn(f64) -> Vec<DVec3>) -> Clip {
    Clip {
        skeleton: Skeleton::kinect_v2_arc(),
        frames: (0..n)
            .map(|i| frame(i, rate_hz, &pose(i as f64 / rate_hz)))
            .collect(),
        rate_hz,
        source: source.to_string(),
    }
}

/// A walk clip of `seconds` at `rate_hz`.
pub fn walk_clip(source: &str, seconds: f64, rate_hz: f64, arm_swing: f64) -> Clip {
    let n = (seconds * rate_hz).round() as usize;
    clip_of(source, n, rate_hz, |t| walk_pose(t, 1.0, arm_swing))
}

/// The same clip with every frame tagged with `emotion` at `intensity`.
pub fn tagged(mut clip: Clip, emotion: &str, intensity: f32) -> Clip {
    let e: Arc<str> = Arc::from(emotion);
    for f in &mut clip.frames {
        f.style = StyleTag {
            emotion: Some(e.clone()),
            intensity,
            fading: None,
        };
    }
    clip
}

/// A decoded GIF: its header, every frame's delay and placement, and the composited
/// images (RGBA) of the frames asked for.
pub struct DecodedGif {
    pub width: u32,
    pub height: u32,
    pub repeat: gif::Repeat,
    /// Per frame, hundredths of a second.
    pub delays: Vec<u16>,
    /// The composited image after each frame in `keep`, RGBA.
    pub images: Vec<(usize, Vec<u8>)>,
}

/// Decodes `path`, compositing every frame onto the canvas (all frames use disposal
/// "keep"), and keeps the images after the frames listed in `keep`.
pub fn decode_gif(path: &std::path::Path, keep: &[usize]) -> DecodedGif {
    let file = std::fs::File::open(path).expect("open gif");
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(file).expect("gif header");
    let (w, h) = (d.width() as u32, d.height() as u32);
    let repeat = d.repeat();
    let mut canvas = vec![0u8; (w * h * 4) as usize];
    let mut delays = Vec::new();
    let mut images = Vec::new();
    while let Some(f) = d.read_next_frame().expect("gif frame") {
        assert_eq!(f.dispose, gif::DisposalMethod::Keep);
        for y in 0..f.height as u32 {
            for x in 0..f.width as u32 {
                let s = ((y * f.width as u32 + x) * 4) as usize;
                if f.buffer[s + 3] == 0 {
                    continue;
                }
                let (cx, cy) = (x + f.left as u32, y + f.top as u32);
                assert!(cx < w && cy < h, "frame outside the canvas");
                let dst = ((cy * w + cx) * 4) as usize;
                canvas[dst..dst + 4].copy_from_slice(&f.buffer[s..s + 4]);
            }
        }
        if keep.contains(&delays.len()) {
            images.push((delays.len(), canvas.clone()));
        }
        delays.push(f.delay);
    }
    DecodedGif {
        width: w,
        height: h,
        repeat,
        delays,
        images,
    }
}

/// Decodes a PNG into (width, height, RGB or RGBA bytes, channels).
pub fn decode_png(path: &std::path::Path) -> (u32, u32, Vec<u8>, usize) {
    let file = std::fs::File::open(path).expect("open png");
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf, info.color_type.samples())
}

/// Pixels of an image (`channels` bytes each, `width` wide) within squared RGB distance
/// `tol2` of `color`, inside the rectangle x in `xs`, y in `ys`: their (x, y).
pub fn pixels_like(
    data: &[u8],
    width: u32,
    channels: usize,
    color: moodcast::render::Rgb,
    tol2: u32,
    xs: std::ops::Range<u32>,
    ys: std::ops::Range<u32>,
) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for y in ys {
        for x in xs.clone() {
            let i = (y * width + x) as usize * channels;
            let Some(px) = data.get(i..i + 3) else {
                continue;
            };
            if moodcast::render::Rgb(px[0], px[1], px[2]).distance2(color) <= tol2 {
                out.push((x, y));
            }
        }
    }
    out
}

/// Pixels that are not the background in the rectangle.
pub fn ink(
    data: &[u8],
    width: u32,
    channels: usize,
    xs: std::ops::Range<u32>,
    ys: std::ops::Range<u32>,
) -> usize {
    let bg = moodcast::render::theme::BACKGROUND;
    let mut n = 0;
    for y in ys {
        for x in xs.clone() {
            let i = (y * width + x) as usize * channels;
            if let Some(px) = data.get(i..i + 3)
                && moodcast::render::Rgb(px[0], px[1], px[2]).distance2(bg) > 300
            {
                n += 1;
            }
        }
    }
    n
}

/// Mean of a set of pixel positions.
pub fn centroid(points: &[(u32, u32)]) -> (f64, f64) {
    let n = points.len().max(1) as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x as f64, b + y as f64));
    (sx / n, sy / n)
}
