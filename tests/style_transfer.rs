//! The offline spectral transfer on synthetic clips: what the equations promise.

use glam::DVec3;
use moodcast::skeleton::{
    Body, Clip, Frame, Joint, JointInfo, KinectJoint, Skeleton, SkeletonKind,
};
use moodcast::style::analysis::classes::BodyClass;
use moodcast::style::analysis::spectrum::{FftPlan, amplitude_phase};
use moodcast::style::model::{
    Analysis, Axis, ChannelModel, ClassModel, JointModel, ModelError, Provenance, StyleModel,
};
use moodcast::style::positional::transfer::{
    BodyScale, TransferError, TransferMode, TransferOptions, stylize_clip,
};
use std::f64::consts::PI;
use std::sync::Arc;

/// A model on `window` bins at `rate` whose only channels are `channels`, each with
/// `delta(k)` per bin and a posture offset.
fn model(
    window: usize,
    rate: f64,
    channels: &[(KinectJoint, Axis)],
    delta: impl Fn(usize) -> f64,
    offset: f64,
) -> StyleModel {
    let bins = window / 2 + 1;
    let zero = || ChannelModel {
        delta: vec![0.0; bins],
        neutral: vec![0.0; bins],
        mean_offset_m: 0.0,
        dc_magnitude_delta_m: 0.0,
    };
    let mut joints: [Option<JointModel>; 25] = Default::default();
    for &(k, axis) in channels {
        let j = joints[k.index()].get_or_insert_with(|| JointModel {
            x: zero(),
            y: zero(),
            z: zero(),
        });
        let c = match axis {
            Axis::X => &mut j.x,
            Axis::Y => &mut j.y,
            Axis::Z => &mut j.z,
        };
        c.delta = (0..bins).map(&delta).collect();
        c.neutral = vec![0.05; bins];
        c.mean_offset_m = offset;
    }
    StyleModel {
        name: "synthetic".into(),
        description: String::new(),
        analysis: Analysis {
            window_s: window as f64 / rate,
            rate_hz: rate,
            window_frames: window,
            window: "hann".into(),
            overlap: 0.5,
        },
        frequencies_hz: (0..bins).map(|k| k as f64 * rate / window as f64).collect(),
        body_size_m: 1.0,
        classes: [
            None,
            None,
            Some(ClassModel {
                pairs: 1,
                actions: vec!["synthetic".into()],
                joints,
            }),
        ],
        rotations: Default::default(),
        provenance: Provenance::default(),
    }
}

/// Pelvis, hips, and a free (parentless, so no bone constrains it) left hand whose x
/// follows `hand_x(t)`; the body faces the sensor at 2 m and walks slowly sideways.
fn free_hand_clip(times_s: &[f64], hand_x: impl Fn(f64) -> f64) -> Clip {
    let j = |name: &str, parent, kinect| JointInfo {
        name: name.into(),
        parent,
        kinect: Some(kinect),
    };
    let sk = Skeleton::new(
        SkeletonKind::Other,
        "free-hand",
        vec![
            j("pelvis", None, KinectJoint::SpineBase),
            j("hip.l", Some(0), KinectJoint::HipLeft),
            j("hip.r", Some(0), KinectJoint::HipRight),
            j("hand.l", None, KinectJoint::HandLeft),
        ],
    )
    .unwrap();
    let poses = times_s.iter().map(|&t| {
        let root = DVec3::new(0.2 * t, 1.0, 2.0);
        let joints = vec![
            Joint::tracked(root),
            Joint::tracked(root + DVec3::new(-0.1, -0.05, 0.0)),
            Joint::tracked(root + DVec3::new(0.1, -0.05, 0.0)),
            Joint::tracked(root + DVec3::new(-0.3 + hand_x(t), 0.3, 0.0)),
        ];
        ((t * 1e6).round() as i64, joints)
    });
    Clip::single_body(Arc::new(sk), 30.0, 0, "synthetic", poses)
}

fn uniform(n: usize, rate: f64) -> Vec<f64> {
    (0..n).map(|i| i as f64 / rate).collect()
}

/// The hand's body-local x track (world x minus the pelvis' x, the body faces the sensor).
fn hand_x(clip: &Clip) -> Vec<f64> {
    clip.frames
        .iter()
        .map(|f| f.bodies[0].joints[3].position.x - f.bodies[0].joints[0].position.x + 0.3)
        .collect()
}

fn spectrum(x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let plan = FftPlan::new(x.len()).unwrap();
    let mut s = plan.make_spectrum();
    plan.forward(x, &mut s, &mut plan.make_scratch()).unwrap();
    let (mut r, mut a) = (vec![0.0; plan.bins()], vec![0.0; plan.bins()]);
    amplitude_phase(&s, x.len(), &mut r, &mut a).unwrap();
    (r, a)
}

fn options(mode: TransferMode, intensity: f64) -> TransferOptions {
    TransferOptions {
        mode,
        intensity,
        body_scale: BodyScale::Off,
        ..TransferOptions::default()
    }
}

#[test]
fn a_sinusoid_raised_by_delta_comes_out_raised_by_delta_with_its_phase() {
    // 120 frames at 30 Hz: 1.5 Hz is bin 6. The model (same bins) raises bin 6 by 0.04 m.
    let (n, k0, amp, delta) = (120usize, 6usize, 0.1, 0.04);
    let f0 = k0 as f64 * 30.0 / n as f64;
    let clip = free_hand_clip(&uniform(n, 30.0), |t| amp * (2.0 * PI * f0 * t + 0.4).sin());
    let m = model(
        n,
        30.0,
        &[(KinectJoint::HandLeft, Axis::X)],
        |k| if k == k0 { delta } else { 0.0 },
        0.0,
    );
    for mode in [TransferMode::Positions, TransferMode::Thesis] {
        let (out, report) = stylize_clip(&clip, &m, &options(mode, 1.0)).unwrap();
        // x carries the delta; y and z are in the model with zero deltas.
        assert_eq!(report.bodies[0].styled_channels, 3);
        let (r0, a0) = spectrum(&hand_x(&clip));
        let (r1, a1) = spectrum(&hand_x(&out));
        assert!(
            (r1[k0] - (r0[k0] + delta)).abs() < 1e-9,
            "{mode}: {} vs {}",
            r1[k0],
            r0[k0] + delta
        );
        assert!(
            (a1[k0] - a0[k0]).abs() < 1e-9,
            "{mode}: phase {} vs {}",
            a1[k0],
            a0[k0]
        );
        for k in (1..r0.len()).filter(|&k| k != k0) {
            assert!((r1[k] - r0[k]).abs() < 1e-9, "{mode}: bin {k} moved");
        }
        // Trajectory and heading pass through.
        for (a, b) in clip.frames.iter().zip(&out.frames) {
            assert_eq!(
                a.bodies[0].joints[0].position,
                b.bodies[0].joints[0].position
            );
            assert_eq!(a.time_us, b.time_us);
        }
    }
    // Intensity scales the change: α = 2 adds 2δ.
    let (out, _) = stylize_clip(&clip, &m, &options(TransferMode::Positions, 2.0)).unwrap();
    let (r1, _) = spectrum(&hand_x(&out));
    assert!((r1[k0] - (amp + 2.0 * delta)).abs() < 1e-9);
}

#[test]
fn the_output_is_the_real_inverse_of_a_hermitian_spectrum() {
    // Re-analysing the output must give exactly the modified half-spectrum: a full
    // complex inverse DFT of its Hermitian extension has no imaginary part.
    let n = 50;
    let clip = free_hand_clip(&uniform(n, 30.0), |t| {
        0.05 * (2.0 * PI * 3.0 * t).cos() + 0.02 * (2.0 * PI * 9.0 * t).sin()
    });
    let m = model(
        n,
        30.0,
        &[(KinectJoint::HandLeft, Axis::X)],
        |k| 0.003 * k as f64,
        0.01,
    );
    let (out, _) = stylize_clip(&clip, &m, &options(TransferMode::Positions, 1.0)).unwrap();
    let y = hand_x(&out);
    let plan = FftPlan::new(n).unwrap();
    let mut half = plan.make_spectrum();
    plan.forward(&y, &mut half, &mut plan.make_scratch())
        .unwrap();
    let mut full: Vec<rustfft::num_complex::Complex64> = (0..n)
        .map(|k| {
            if k <= n / 2 {
                half[k]
            } else {
                half[n - k].conj()
            }
        })
        .collect();
    rustfft::FftPlanner::new()
        .plan_fft_inverse(n)
        .process(&mut full);
    for (t, c) in full.iter().enumerate() {
        assert!(
            (c.im / n as f64).abs() < 1e-12,
            "sample {t}: imaginary part {}",
            c.im
        );
        assert!((c.re / n as f64 - y[t]).abs() < 1e-12);
    }
    // And the posture offset moved the mean by exactly 0.01 m.
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!((mean(&y) - mean(&hand_x(&clip)) - 0.01).abs() < 1e-12);
}

#[test]
fn clips_of_any_length_and_rate_transfer() {
    // The model is learned at 30 Hz on 60-sample windows (0.5 Hz bins); inputs at 25, 30,
    // 60 and 120 Hz, 21 to 700 samples, one with dropped frames.
    let m = model(
        60,
        30.0,
        &[(KinectJoint::HandLeft, Axis::X)],
        |k| if (2..=4).contains(&k) { 0.05 } else { 0.0 },
        0.0,
    );
    let mut dropped = uniform(200, 30.0);
    dropped.retain(|t| ((t * 30.0).round() as usize) % 7 != 3);
    for times in [
        uniform(21, 30.0),
        uniform(97, 25.0),
        uniform(240, 60.0),
        uniform(700, 120.0),
        dropped,
    ] {
        let f0 = 1.5;
        let clip = free_hand_clip(&times, |t| 0.1 * (2.0 * PI * f0 * t).sin());
        let (out, report) =
            stylize_clip(&clip, &m, &options(TransferMode::Positions, 1.0)).unwrap();
        assert_eq!(out.frames.len(), clip.frames.len());
        let b = &report.bodies[0];
        let y = hand_x(&out);
        assert!(y.iter().all(|v| v.is_finite()));
        // The 1.5 Hz swing got bigger (its peak grows by up to the model's 5 cm).
        let peak = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let (before, after) = (peak(&hand_x(&clip)), peak(&y));
        assert!(
            after > before + 0.02,
            "{} samples at {} Hz: peak {before} -> {after}",
            b.grid_samples,
            b.rate_hz
        );
    }
}

#[test]
fn intensity_zero_returns_the_input_exactly() {
    let clip = free_hand_clip(&uniform(90, 30.0), |t| 0.1 * (2.0 * PI * 2.0 * t).sin());
    let m = model(60, 30.0, &[(KinectJoint::HandLeft, Axis::X)], |_| 0.05, 0.1);
    for mode in [
        TransferMode::Positions,
        TransferMode::Thesis,
        TransferMode::Ratio,
    ] {
        let (out, _) = stylize_clip(&clip, &m, &options(mode, 0.0)).unwrap();
        assert_eq!(out.frames, clip.frames, "{mode}");
        assert_eq!(out.source, clip.source);
    }
}

/// A full Kinect v2 body walking in a circle, every joint moving.
fn kinect_walk(frames: usize) -> Clip {
    let sk = Skeleton::kinect_v2_arc();
    let rest = |k: KinectJoint| -> DVec3 {
        use KinectJoint::*;
        let (x, y, z) = match k {
            SpineBase => (0.0, 1.0, 0.0),
            SpineMid => (0.0, 1.25, 0.0),
            SpineShoulder => (0.0, 1.5, 0.0),
            Neck => (0.0, 1.6, 0.0),
            Head => (0.0, 1.75, 0.02),
            ShoulderLeft => (-0.2, 1.45, 0.0),
            ElbowLeft => (-0.25, 1.2, 0.0),
            WristLeft => (-0.27, 0.95, 0.02),
            HandLeft => (-0.27, 0.88, 0.03),
            HandTipLeft => (-0.27, 0.8, 0.04),
            ThumbLeft => (-0.24, 0.9, 0.06),
            HipLeft => (-0.1, 0.95, 0.0),
            KneeLeft => (-0.1, 0.52, 0.02),
            AnkleLeft => (-0.1, 0.1, 0.0),
            FootLeft => (-0.1, 0.05, 0.1),
            _ => {
                let m = rest_mirror(k);
                (-m.x, m.y, m.z)
            }
        };
        DVec3::new(x, y, z)
    };
    fn rest_mirror(k: KinectJoint) -> DVec3 {
        use KinectJoint::*;
        match k.mirror() {
            ShoulderLeft => DVec3::new(-0.2, 1.45, 0.0),
            ElbowLeft => DVec3::new(-0.25, 1.2, 0.0),
            WristLeft => DVec3::new(-0.27, 0.95, 0.02),
            HandLeft => DVec3::new(-0.27, 0.88, 0.03),
            HandTipLeft => DVec3::new(-0.27, 0.8, 0.04),
            ThumbLeft => DVec3::new(-0.24, 0.9, 0.06),
            HipLeft => DVec3::new(-0.1, 0.95, 0.0),
            KneeLeft => DVec3::new(-0.1, 0.52, 0.02),
            AnkleLeft => DVec3::new(-0.1, 0.1, 0.0),
            FootLeft => DVec3::new(-0.1, 0.05, 0.1),
            _ => DVec3::ZERO,
        }
    }
    let frames: Vec<(i64, Vec<Joint>)> = (0..frames)
        .map(|i| {
            let t = i as f64 / 30.0;
            let yaw = 0.3 * t;
            let centre = DVec3::new(1.5 * yaw.sin(), 0.0, 3.0 - 1.5 * yaw.cos());
            let q = glam::DQuat::from_rotation_y(yaw);
            let joints = KinectJoint::ALL
                .iter()
                .map(|&k| {
                    let mut p = rest(k);
                    let phase = k.index() as f64 * 0.37;
                    p += DVec3::new(
                        0.02 * (7.0 * t + phase).sin(),
                        0.015 * (11.0 * t + phase).cos(),
                        0.05 * (6.3 * t + phase).sin(),
                    );
                    Joint::tracked(centre + q * p)
                })
                .collect();
            ((t * 1e6).round() as i64, joints)
        })
        .collect();
    Clip::single_body(sk, 30.0, 3, "kinect-walk", frames)
}

#[test]
fn bone_lengths_after_transfer_equal_the_inputs() {
    let clip = kinect_walk(150);
    let every: Vec<(KinectJoint, Axis)> = KinectJoint::ALL
        .iter()
        .filter(|k| !matches!(k, KinectJoint::HandTipLeft | KinectJoint::ThumbRight))
        .flat_map(|&k| Axis::ALL.map(|a| (k, a)))
        .collect();
    let m = model(60, 30.0, &every, |k| 0.02 / (1.0 + k as f64), -0.03);
    for mode in [
        TransferMode::Positions,
        TransferMode::Thesis,
        TransferMode::Ratio,
    ] {
        let (out, report) = stylize_clip(&clip, &m, &options(mode, 1.5)).unwrap();
        // The model has no HandTipLeft: it takes its nearest modelled ancestor's
        // (HandLeft's) change instead of following rigidly.
        assert!(
            !report.bodies[0]
                .following_joints
                .contains(&"HandTipLeft".to_string())
        );
        let mut moved = 0.0f64;
        for (a, b) in clip.frames.iter().zip(&out.frames) {
            let (ja, jb) = (&a.bodies[0].joints, &b.bodies[0].joints);
            for (p, c) in clip.skeleton.bones() {
                let want = ja[p].position.distance(ja[c].position);
                let got = jb[p].position.distance(jb[c].position);
                assert!(
                    ((got - want) / want).abs() < 1e-9,
                    "{mode}: bone {p}->{c}: {got} vs {want}"
                );
            }
            for (x, y) in ja.iter().zip(jb) {
                moved = moved.max(x.position.distance(y.position));
            }
        }
        assert!(
            moved > 0.01,
            "{mode}: the style moved joints by at most {moved} m"
        );
    }
}

#[test]
fn body_size_scales_the_deltas() {
    let (n, k0) = (120usize, 6usize);
    let clip = free_hand_clip(&uniform(n, 30.0), |t| 0.1 * (2.0 * PI * 1.5 * t).sin());
    let m = model(
        n,
        30.0,
        &[(KinectJoint::HandLeft, Axis::X)],
        |k| if k == k0 { 0.04 } else { 0.0 },
        0.0,
    );
    let o = TransferOptions {
        body_scale: BodyScale::Fixed(0.5),
        ..TransferOptions::default()
    };
    let (out, report) = stylize_clip(&clip, &m, &o).unwrap();
    assert_eq!(report.bodies[0].scale, 0.5);
    let (r, _) = spectrum(&hand_x(&out));
    assert!((r[k0] - 0.12).abs() < 1e-9, "{}", r[k0]);
    // Thesis mode never scales.
    let o = TransferOptions {
        mode: TransferMode::Thesis,
        ..o
    };
    let (out, _) = stylize_clip(&clip, &m, &o).unwrap();
    let (r, _) = spectrum(&hand_x(&out));
    assert!((r[k0] - 0.14).abs() < 1e-9, "{}", r[k0]);
}

#[test]
fn a_class_the_model_lacks_falls_back_and_says_so() {
    let clip = kinect_walk(60);
    let m = model(60, 30.0, &[(KinectJoint::HandLeft, Axis::X)], |_| 0.01, 0.0);
    let o = TransferOptions {
        class: Some(BodyClass::UpperBody),
        ..TransferOptions::default()
    };
    let (_, report) = stylize_clip(&clip, &m, &o).unwrap();
    assert_eq!(report.bodies[0].class, BodyClass::WholeBody);
    assert!(
        report.warnings[0].contains("no upper-body pairs"),
        "{:?}",
        report.warnings
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let m = model(60, 30.0, &[(KinectJoint::HandLeft, Axis::X)], |_| 0.01, 0.0);
    let o = TransferOptions::default();
    // Empty and one-frame clips.
    let mut clip = kinect_walk(1);
    let e = stylize_clip(&clip, &m, &o).unwrap_err().to_string();
    assert!(
        e.contains("kinect-walk") && e.contains("1 frame(s)") && e.contains("at least 2"),
        "{e}"
    );
    clip.frames.clear();
    let e = stylize_clip(&clip, &m, &o).unwrap_err().to_string();
    assert!(e.contains("no frames"), "{e}");
    // Non-finite joint.
    let mut clip = kinect_walk(30);
    clip.frames[12].bodies[0].joints[KinectJoint::ElbowRight.index()]
        .position
        .z = f64::INFINITY;
    let e = stylize_clip(&clip, &m, &o).unwrap_err().to_string();
    assert!(
        e.contains("frame 12") && e.contains("ElbowRight") && e.contains("not finite"),
        "{e}"
    );
    // Intensity out of range or NaN.
    let clip = kinect_walk(30);
    for a in [-0.1, 2.5, f64::NAN] {
        let e = stylize_clip(
            &clip,
            &m,
            &TransferOptions {
                intensity: a,
                ..o.clone()
            },
        )
        .unwrap_err();
        assert!(matches!(e, TransferError::Intensity(_)), "{e}");
        assert!(e.to_string().contains("0..=2"));
    }
    // A skeleton with no Kinect twins (a BVH without a joint map).
    let j = |name: &str, parent| JointInfo {
        name: name.into(),
        parent,
        kinect: None,
    };
    let sk = Skeleton::new(
        SkeletonKind::Bvh,
        "mystery",
        vec![j("root", None), j("arm", Some(0))],
    )
    .unwrap();
    let bare = Clip {
        skeleton: Arc::new(sk),
        frames: clip
            .frames
            .iter()
            .map(|f| Frame {
                bodies: vec![Body {
                    id: 0,
                    joints: f.bodies[0].joints[..2].to_vec(),
                }],
                ..f.clone()
            })
            .collect(),
        rate_hz: 30.0,
        source: "mystery.bvh".into(),
    };
    let e = stylize_clip(&bare, &m, &o).unwrap_err().to_string();
    assert!(e.contains("mystery") && e.contains("joint map"), "{e}");
    // A model file for another skeleton, and an unknown style.
    let json = m.to_json().replace("\"kinect-v2\"", "\"nite2\"");
    let e = StyleModel::from_json(&json, "other.json").unwrap_err();
    assert!(matches!(e, ModelError::WrongSkeleton { .. }));
    assert!(
        e.to_string().contains("other.json") && e.to_string().contains("nite2"),
        "{e}"
    );
    let e = StyleModel::resolve("fear").unwrap_err().to_string();
    assert!(
        e.contains("no shipped style named 'fear'") && e.contains("known styles"),
        "{e}"
    );
}

#[test]
fn a_real_bvh_walk_keeps_its_bones_path_and_heading() {
    let path =
        moodcast::testdata::fixtures().join("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let (clip, _) = moodcast::formats::read_clip(&path, &Default::default()).unwrap();
    for emotion in ["angry", "happy", "sad"] {
        let m = StyleModel::builtin(emotion).unwrap();
        let (out, report) = stylize_clip(&clip, &m, &TransferOptions::default()).unwrap();
        let b = &report.bodies[0];
        assert_eq!(b.class, BodyClass::WholeBody);
        // Spine, clavicles and toe ends follow; joint_Root passes through.
        for j in ["joint_Root", "Spine", "Shoulder_L", "Toes_L_End"] {
            assert!(
                b.following_joints.iter().any(|f| f == j),
                "{emotion}: {j} not in {:?}",
                b.following_joints
            );
        }
        let restorer = moodcast::post::bones::BoneRestorer::new(&clip.skeleton);
        let hips = clip.skeleton.index_of("Hips").unwrap();
        let root = clip.skeleton.index_of("joint_Root").unwrap();
        for (a, o) in clip.frames.iter().zip(&out.frames) {
            let (ja, jo) = (&a.bodies[0].joints, &o.bodies[0].joints);
            for &(p, c) in restorer.bones() {
                let want = ja[p].position.distance(ja[c].position);
                let got = jo[p].position.distance(jo[c].position);
                assert!(
                    (got - want).abs() <= 1e-9 * want.max(1e-3),
                    "{emotion}: bone {p}->{c}: {got} vs {want}"
                );
            }
            assert_eq!(ja[root].position, jo[root].position);
            let (h0, h1) = (ja[hips].position, jo[hips].position);
            assert!(
                (h0.x - h1.x).abs() < 1e-12 && (h0.z - h1.z).abs() < 1e-12,
                "{emotion}: the path moved"
            );
        }
    }
}

#[test]
fn a_nite2_body_is_styled_through_its_kinect_twins() {
    use moodcast::skeleton::NiteJoint;
    let walk = kinect_walk(90);
    let sk = Arc::new(Skeleton::nite2());
    let frames = walk
        .frames
        .iter()
        .map(|f| Frame {
            bodies: vec![Body {
                id: 1,
                joints: NiteJoint::ALL
                    .iter()
                    .map(|n| f.bodies[0].joints[n.kinect().index()])
                    .collect(),
            }],
            ..f.clone()
        })
        .collect();
    let clip = Clip {
        skeleton: sk.clone(),
        frames,
        rate_hz: 30.0,
        source: "nite".into(),
    };
    let m = StyleModel::builtin("angry").unwrap();
    let (out, report) = stylize_clip(&clip, &m, &TransferOptions::default()).unwrap();
    // 15 joints, each a Kinect twin the model has (NiTE2's hands are Kinect's HandLeft/Right).
    assert_eq!(report.bodies[0].styled_channels, 45);
    for (a, b) in clip.frames.iter().zip(&out.frames) {
        for (p, c) in sk.bones() {
            let (ja, jb) = (&a.bodies[0].joints, &b.bodies[0].joints);
            let want = ja[p].position.distance(ja[c].position);
            let got = jb[p].position.distance(jb[c].position);
            assert!(((got - want) / want).abs() < 1e-9);
        }
    }
}
