//! Plots through the library: the spectrum's axes cover the requested range and its peak
//! is drawn where the known signal puts it; style-model and features charts decode with
//! one chart per axis × class and per cue; bad joints and empty clips are clear errors.

mod render_support;

use glam::DVec3;
use moodcast::render::plots::{self, SpectrumPlot};
use moodcast::render::{RenderError, theme};
use moodcast::skeleton::{Clip, KinectJoint};
use moodcast::style::analysis::classes::BodyClass;
use moodcast::style::model::{
    Analysis, Axis, ChannelModel, ClassModel, JointModel, Provenance, StyleModel,
};
use render_support as rs;

/// A standing T-pose whose right hand bobs up and down at `hz` with amplitude `amp_m`.
fn bobbing_hand(n: usize, rate: f64, hz: f64, amp_m: f64) -> Clip {
    rs::clip_of("bob.mcr", n, rate, |t| {
        let mut p = rs::t_pose(DVec3::new(0.3, 0.95, rs::DEPTH_M));
        p[KinectJoint::HandRight.index()].y += amp_m * (std::f64::consts::TAU * hz * t).sin();
        p
    })
}

#[test]
fn spectrum_axes_cover_the_requested_range_and_the_peak_sits_at_its_frequency() {
    let dir = tempfile::tempdir().unwrap();
    // 4 s at 30 Hz: 2 Hz falls exactly on bin 8 (0.25 Hz bins), amplitude 5 cm.
    let clip = bobbing_hand(120, 30.0, 2.0, 0.05);
    let other = bobbing_hand(90, 30.0, 1.0, 0.02);
    let clips = [
        (&clip, "bob 2 Hz".to_string()),
        (&other, "bob 1 Hz".to_string()),
    ];
    let spectrum = plots::joint_spectrum(&clip, "HandRight", Axis::Y).unwrap();
    assert_eq!(spectrum.samples, 120);
    assert!((spectrum.freqs_hz[8] - 2.0).abs() < 1e-9);
    assert!(
        (spectrum.amplitude_m[8] - 0.05).abs() < 1e-6,
        "{}",
        spectrum.amplitude_m[8]
    );

    let mut plot = SpectrumPlot::new("handright", Axis::Y);
    plot.max_hz = Some(5.0);
    let path = dir.path().join("s.png");
    let s = plots::plot_spectrum(&clips, &plot, &path).unwrap();
    let layout = &s.charts[0];
    assert_eq!(
        layout.x_range,
        (0.0, 5.0),
        "the x axis is the asked 0..5 Hz"
    );
    assert!(layout.x_ticks.first() == Some(&0.0) && layout.x_ticks.last() == Some(&5.0));
    assert!(
        layout.y_range.0 <= 0.0 && layout.y_range.1 >= 5.0,
        "{:?}",
        layout.y_range
    );
    let (w, h, data, ch) = rs::decode_png(&path);
    assert_eq!((w, h), (800, 500));
    let (px, py) = layout.px(2.0, 5.0);
    let near = rs::pixels_like(
        &data,
        w,
        ch,
        theme::series_color(0),
        40,
        px as u32 - 3..px as u32 + 4,
        py as u32 - 3..py as u32 + 4,
    );
    assert!(!near.is_empty(), "no peak drawn at ({px}, {py})");
    let (qx, qy) = layout.px(1.0, 2.0);
    let near = rs::pixels_like(
        &data,
        w,
        ch,
        theme::series_color(1),
        40,
        qx as u32 - 3..qx as u32 + 4,
        qy as u32 - 3..qy as u32 + 4,
    );
    assert!(!near.is_empty(), "no 1 Hz peak of the second clip");

    // By default the axis runs to the Nyquist frequency.
    let path = dir.path().join("full.png");
    let s = plots::plot_spectrum(&clips, &SpectrumPlot::new("HandRight", Axis::Y), &path).unwrap();
    assert_eq!(s.charts[0].x_range, (0.0, 15.0));
}

#[test]
fn spectrum_errors_name_the_joint_and_list_the_valid_ones() {
    let dir = tempfile::tempdir().unwrap();
    let clip = bobbing_hand(30, 30.0, 2.0, 0.05);
    let path = dir.path().join("x.png");
    let e = plots::plot_spectrum(
        &[(&clip, "a".into())],
        &SpectrumPlot::new("Tail", Axis::X),
        &path,
    )
    .unwrap_err();
    assert!(matches!(e, RenderError::UnknownJoint { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("'Tail'") && msg.contains("HandRight") && msg.contains("SpineBase"),
        "{msg}"
    );
    assert!(!path.exists());
    let empty = Clip {
        frames: Vec::new(),
        source: "empty.mcr".into(),
        ..clip.clone()
    };
    let e = plots::plot_spectrum(
        &[(&empty, "e".into())],
        &SpectrumPlot::new("HandRight", Axis::X),
        &path,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("empty.mcr") && e.to_string().contains("no frames"),
        "{e}"
    );
    let e = plots::plot_features(&[(&empty, "e".into())], (400, 260), &path).unwrap_err();
    assert!(e.to_string().contains("empty.mcr"), "{e}");
    let mut bad = SpectrumPlot::new("HandRight", Axis::X);
    bad.max_hz = Some(-1.0);
    assert!(plots::plot_spectrum(&[(&clip, "a".into())], &bad, &path).is_err());
    let e = plots::plot_spectrum(
        &[(&clip, "a".into())],
        &SpectrumPlot::new("HandRight", Axis::X),
        &dir.path().join("no/dir/x.png"),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("no/dir/x.png") && e.to_string().contains("cannot write"),
        "{e}"
    );
    assert!(!path.exists());
}

fn channel(delta: Vec<f64>, neutral: Vec<f64>) -> ChannelModel {
    ChannelModel {
        delta,
        neutral,
        mean_offset_m: 0.01,
        dc_magnitude_delta_m: 0.0,
    }
}

/// A model whose whole-body and upper-body classes add 3 cm at 1 Hz to HandRight y.
fn model() -> StyleModel {
    let freqs: Vec<f64> = (0..=30).map(|k| k as f64 * 0.25).collect();
    let bump = |hz: f64, cm: f64| {
        freqs
            .iter()
            .map(|&f| {
                if (f - hz).abs() < 1e-9 {
                    cm / 100.0
                } else {
                    0.0
                }
            })
            .collect::<Vec<_>>()
    };
    let mut joints: [Option<JointModel>; 25] = Default::default();
    for k in [KinectJoint::HandRight, KinectJoint::ElbowRight] {
        joints[k.index()] = Some(JointModel {
            x: channel(bump(2.0, -1.0), bump(1.0, 2.0)),
            y: channel(bump(1.0, 3.0), bump(1.0, 4.0)),
            z: channel(vec![0.0; freqs.len()], vec![0.0; freqs.len()]),
        });
    }
    let class = ClassModel {
        pairs: 1,
        actions: vec!["walk".into()],
        joints,
    };
    let mut classes: [Option<ClassModel>; 3] = Default::default();
    classes[BodyClass::WholeBody.index()] = Some(class.clone());
    classes[BodyClass::UpperBody.index()] = Some(class);
    StyleModel {
        name: "test-angry".into(),
        description: "a test".into(),
        analysis: Analysis {
            window_s: 4.0,
            rate_hz: 15.0,
            window_frames: 60,
            window: "hann".into(),
            overlap: 0.5,
        },
        frequencies_hz: freqs,
        body_size_m: 1.0,
        classes,
        rotations: Default::default(),
        provenance: Provenance::default(),
    }
}

#[test]
fn style_plot_has_a_chart_per_axis_and_class_with_the_added_amplitude() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("style.png");
    let s = plots::plot_style(&model(), "handright", (420, 300), None, &path).unwrap();
    assert_eq!(s.charts.len(), 6, "2 classes x 3 axes");
    let (w, h, data, ch) = rs::decode_png(&path);
    assert_eq!((w, h), (3 * 420, 40 + 2 * 300));
    for (i, layout) in s.charts.iter().enumerate() {
        assert!(
            layout.x_range.0 <= 0.0 && layout.x_range.1 >= 7.5,
            "chart {i}: {:?}",
            layout.x_range
        );
    }
    // y charts (index 1 and 4): the added 3 cm at 1 Hz.
    for i in [1, 4] {
        let (px, py) = s.charts[i].px(1.0, 3.0);
        let near = rs::pixels_like(
            &data,
            w,
            ch,
            theme::series_color(1),
            40,
            px as u32 - 3..px as u32 + 4,
            py as u32 - 3..py as u32 + 4,
        );
        assert!(!near.is_empty(), "chart {i}: nothing at 1 Hz, 3 cm");
    }
    // x charts: a negative delta is inside the y range.
    assert!(s.charts[0].y_range.0 <= -1.0);
    let zoom = plots::plot_style(&model(), "HandRight", (420, 300), Some(3.0), &path).unwrap();
    assert!(zoom.charts.iter().all(|l| l.x_range == (0.0, 3.0)));
    let e = plots::plot_style(
        &model(),
        "KneeLeft",
        (420, 300),
        Some(5.0),
        &dir.path().join("k.png"),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("HandRight") && e.to_string().contains("ElbowRight"),
        "{e}"
    );
    assert!(!dir.path().join("k.png").exists());
}

#[test]
fn features_plot_has_a_chart_per_cue_with_a_bar_per_clip() {
    let dir = tempfile::tempdir().unwrap();
    let a = rs::walk_clip("walk.bvh", 2.0, 30.0, 0.3);
    let b = rs::walk_clip("walk-big.bvh", 2.0, 30.0, 0.8);
    let path = dir.path().join("f.png");
    let s = plots::plot_features(
        &[(&a, "calm".into()), (&b, "wide arms".into())],
        (400, 260),
        &path,
    )
    .unwrap();
    assert_eq!(
        s.charts.len(),
        moodcast::style::analysis::features::Cue::ALL.len()
    );
    let (w, h, data, ch) = rs::decode_png(&path);
    assert_eq!((w, h), (3 * 400, 40 + 4 * 260));
    for layout in &s.charts {
        assert_eq!(layout.x_range, (0.0, 2.0), "two bars");
        assert!(layout.y_range.0 <= 0.0 && layout.y_range.1 >= 0.0);
    }
    // Both clips' colours appear in the image.
    for i in 0..2 {
        let px = rs::pixels_like(&data, w, ch, theme::series_color(i), 0, 0..w, 0..h);
        assert!(px.len() > 100, "clip {i}'s bars");
    }
}
