//! Skeleton previews through the library: decode every output with the gif/png crates and
//! check frame count, size, loop flag, frame delays against the clip's rate, one panel
//! per input, and the skeleton's pixels where a known pose puts them.

mod render_support;

use glam::DVec3;
use moodcast::render::{
    self, Panel, RenderError, RenderOptions, ViewSet, animate_gif, contact_sheet_png, part_color,
    scene,
};
use moodcast::skeleton::{BodyPart, Clip, Frame};
use render_support as rs;

fn t_pose_clip(n: usize) -> Clip {
    rs::clip_of("t-pose.mcr", n, 30.0, |_| {
        rs::t_pose(DVec3::new(0.0, 0.95, rs::DEPTH_M))
    })
}

#[test]
fn gif_has_the_frames_size_loop_and_delays_of_the_clip_rate() {
    let dir = tempfile::tempdir().unwrap();
    let a = rs::walk_clip("walk.bvh", 2.0, 30.0, 0.3);
    let b = rs::tagged(
        rs::walk_clip("walk-angry.mcr", 2.0, 30.0, 0.7),
        "angry",
        1.0,
    );
    let path = dir.path().join("p.gif");
    let s = animate_gif(
        &[Panel::new(&a), Panel::new(&b)],
        &RenderOptions::default(),
        &path,
    )
    .unwrap();
    let g = rs::decode_gif(&path, &[]);
    assert_eq!((g.width, g.height), (640, 400));
    assert_eq!((s.width, s.height, s.fps), (640, 400, 30.0));
    assert_eq!(g.repeat, gif::Repeat::Infinite);
    // 60 frames spanning 59/30 s: one GIF frame per clip frame.
    assert_eq!(g.delays.len(), 60);
    assert_eq!(s.frames, 60);
    for n in 1..=g.delays.len() {
        let played: u32 = g.delays[..n].iter().map(|&d| d as u32).sum();
        let real = 100.0 * n as f64 / 30.0;
        assert!(
            (played as f64 - real).abs() <= 0.5 + 1e-9,
            "after {n} frames: {played} cs vs {real}"
        );
    }
    assert!(g.delays.iter().all(|&d| d == 3 || d == 4));

    // A chosen rate: 10 fps shows every third clip frame for 1/10 s.
    let path10 = dir.path().join("p10.gif");
    let opts = RenderOptions {
        fps: Some(10.0),
        ..RenderOptions::default()
    };
    animate_gif(&[Panel::new(&a)], &opts, &path10).unwrap();
    let g = rs::decode_gif(&path10, &[]);
    assert_eq!(g.width, 320);
    assert_eq!(g.delays, vec![10; 20]);

    // A 60 Hz clip plays every second frame at 30 fps; 25 Hz plays at 25 fps (4 cs).
    let fast = rs::walk_clip("fast.bvh", 1.0, 60.0, 0.3);
    let path60 = dir.path().join("p60.gif");
    let s = animate_gif(&[Panel::new(&fast)], &RenderOptions::default(), &path60).unwrap();
    assert_eq!(s.fps, 30.0);
    let g = rs::decode_gif(&path60, &[]);
    assert_eq!(g.delays.len(), 30);
    let pal = rs::walk_clip("pal.bvh", 1.0, 25.0, 0.3);
    let path25 = dir.path().join("p25.gif");
    animate_gif(&[Panel::new(&pal)], &RenderOptions::default(), &path25).unwrap();
    assert!(rs::decode_gif(&path25, &[]).delays.iter().all(|&d| d == 4));
}

#[test]
fn every_input_gets_a_panel_with_a_figure_and_a_header() {
    let dir = tempfile::tempdir().unwrap();
    let clips: Vec<Clip> = (0..3)
        .map(|i| rs::walk_clip(&format!("walk{i}.bvh"), 0.5, 30.0, 0.2 + 0.2 * i as f64))
        .collect();
    let panels: Vec<Panel> = clips.iter().map(Panel::new).collect();
    for views in [ViewSet::Front, ViewSet::Both] {
        let path = dir.path().join("three.gif");
        let opts = RenderOptions {
            cell_width: 200,
            cell_height: 260,
            views,
            ..RenderOptions::default()
        };
        animate_gif(&panels, &opts, &path).unwrap();
        let g = rs::decode_gif(&path, &[0]);
        let cells = 3 * views.list().len() as u32;
        assert_eq!((g.width, g.height), (200 * cells, 260));
        let img = &g.images[0].1;
        let header = scene::header_height(2);
        for c in 0..cells {
            let xs = c * 200 + 4..c * 200 + 196;
            assert!(
                rs::ink(img, g.width, 4, xs.clone(), header + 2..230) > 200,
                "cell {c} has no figure"
            );
            let trunk = rs::pixels_like(
                img,
                g.width,
                4,
                part_color(BodyPart::Trunk),
                30,
                xs.clone(),
                header..260,
            );
            assert!(!trunk.is_empty(), "cell {c}: no trunk pixels");
            if c % views.list().len() as u32 == 0 {
                assert!(
                    rs::ink(img, g.width, 4, xs, 0..header) > 100,
                    "cell {c} has no header text"
                );
            }
        }
    }
}

/// Pixels of `part`'s colour in the first GIF frame.
fn part_pixels(img: &[u8], width: u32, height: u32, part: BodyPart) -> Vec<(u32, u32)> {
    rs::pixels_like(img, width, 4, part_color(part), 30, 0..width, 0..height)
}

#[test]
fn a_t_pose_lands_where_the_front_and_side_views_put_it() {
    let dir = tempfile::tempdir().unwrap();
    let clip = t_pose_clip(3);
    let path = dir.path().join("t.gif");
    let opts = RenderOptions {
        views: ViewSet::Both,
        ..RenderOptions::default()
    };
    animate_gif(&[Panel::new(&clip)], &opts, &path).unwrap();
    let g = rs::decode_gif(&path, &[0]);
    assert_eq!(g.width, 640);
    let img = &g.images[0].1;
    let front = |part| -> Vec<(u32, u32)> {
        part_pixels(img, g.width, g.height, part)
            .into_iter()
            .filter(|p| p.0 < 320)
            .collect()
    };
    let side = |part| -> Vec<(u32, u32)> {
        part_pixels(img, g.width, g.height, part)
            .into_iter()
            .filter(|p| p.0 >= 320)
            .collect()
    };
    // Front view, the performer faces us: the left arm is on screen right, the right arm
    // on screen left, both level at shoulder height, above the legs; the head on top.
    let (la, ra, ll, rl, head) = (
        front(BodyPart::ArmLeft),
        front(BodyPart::ArmRight),
        front(BodyPart::LegLeft),
        front(BodyPart::LegRight),
        front(BodyPart::Head),
    );
    for (name, px) in [
        ("left arm", &la),
        ("right arm", &ra),
        ("left leg", &ll),
        ("right leg", &rl),
        ("head", &head),
    ] {
        assert!(px.len() > 30, "{name}: {} pixels", px.len());
    }
    let centre = 160.0;
    let (lax, lay) = rs::centroid(&la);
    let (rax, ray) = rs::centroid(&ra);
    assert!(
        lax > centre + 60.0 && rax < centre - 60.0,
        "arms at x {lax} / {rax}"
    );
    let arm_rows = la.iter().chain(&ra).map(|p| p.1);
    let (top, bottom) = (arm_rows.clone().min().unwrap(), arm_rows.max().unwrap());
    assert!(
        bottom - top < 20,
        "a horizontal arm spans rows {top}..{bottom}"
    );
    let (llx, lly) = rs::centroid(&ll);
    let (rlx, rly) = rs::centroid(&rl);
    assert!(llx > centre && rlx < centre, "legs at x {llx} / {rlx}");
    assert!(lly > lay + 60.0 && rly > ray + 60.0, "legs below the arms");
    let (_, hy) = rs::centroid(&head);
    assert!(hy < lay, "head above the shoulders");
    // Side view: the sideways arms point at the camera, so they stay within a few pixels
    // of the trunk's column.
    let trunk = side(BodyPart::Trunk);
    let (tx, _) = rs::centroid(&trunk);
    for (name, px) in [
        ("right arm", side(BodyPart::ArmRight)),
        ("right leg", side(BodyPart::LegRight)),
    ] {
        assert!(!px.is_empty(), "side view: no {name} pixels");
        let spread = px
            .iter()
            .map(|p| (p.0 as f64 - tx).abs())
            .fold(0.0, f64::max);
        assert!(
            spread < 25.0,
            "side view {name} spreads {spread} px from the trunk"
        );
    }
    // The ground line: a row of ground-coloured pixels below the feet in both views.
    let ground = rs::pixels_like(img, g.width, 4, render::theme::GROUND, 30, 0..640, 0..400);
    let lowest_foot = ll.iter().chain(&rl).map(|p| p.1).max().unwrap();
    assert!(
        ground
            .iter()
            .filter(|p| p.1 >= lowest_foot.saturating_sub(4))
            .count()
            > 400
    );
}

#[test]
fn contact_sheet_has_a_row_per_clip_and_a_figure_per_key_frame() {
    let dir = tempfile::tempdir().unwrap();
    let a = rs::walk_clip("walk.bvh", 2.0, 30.0, 0.3);
    let b = rs::tagged(rs::walk_clip("sad.mcr", 2.0, 30.0, 0.1), "sad", 0.8);
    let path = dir.path().join("sheet.png");
    let opts = RenderOptions {
        key_frames: 5,
        ..RenderOptions::sheet()
    };
    let s = contact_sheet_png(&[Panel::new(&a), Panel::new(&b)], &opts, &path).unwrap();
    let (w, h, data, ch) = rs::decode_png(&path);
    assert_eq!((w, h), (s.width, s.height));
    assert_eq!(w, 5 * 200);
    let header = scene::header_height(2);
    let row_h = header + 250;
    assert_eq!(h, 2 * row_h + scene::LINE + 2 * scene::PAD);
    for row in 0..2 {
        let y0 = row * row_h + header;
        for k in 0..5 {
            let n = rs::ink(&data, w, ch, k * 200 + 4..k * 200 + 196, y0 + 4..y0 + 220);
            assert!(n > 200, "row {row} key frame {k}: {n} ink pixels");
        }
    }
}

#[test]
fn bad_input_gives_clear_errors_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = rs::walk_clip("walk.bvh", 0.5, 30.0, 0.3);
    let empty = Clip {
        frames: Vec::new(),
        source: "empty.mcr".into(),
        ..good.clone()
    };
    let path = dir.path().join("e.gif");
    let e = render::write_preview(
        &[Panel::new(&good), Panel::new(&empty)],
        &RenderOptions::default(),
        &path,
    )
    .unwrap_err();
    assert!(matches!(e, RenderError::EmptyClip(_)), "{e}");
    assert!(
        e.to_string().contains("empty.mcr") && e.to_string().contains("no frames"),
        "{e}"
    );
    assert!(!path.exists());
    // Frames without any drawable joint.
    let mut blank = good.clone();
    blank.source = "blank.mcr".into();
    for f in &mut blank.frames {
        *f = Frame {
            time_us: f.time_us,
            ..Frame::default()
        };
    }
    let e =
        render::write_preview(&[Panel::new(&blank)], &RenderOptions::default(), &path).unwrap_err();
    assert!(e.to_string().contains("blank.mcr"), "{e}");
    assert!(!path.exists(), "a failed render leaves no file");
    // A path that cannot be written.
    let bad = dir.path().join("no/such/dir/p.gif");
    let e =
        render::write_preview(&[Panel::new(&good)], &RenderOptions::default(), &bad).unwrap_err();
    assert!(matches!(e, RenderError::Io { .. }), "{e}");
    assert!(
        e.to_string().contains("no/such/dir/p.gif") && e.to_string().contains("cannot write"),
        "{e}"
    );
    // An unknown extension, a silly size and rate.
    let e = render::write_preview(
        &[Panel::new(&good)],
        &RenderOptions::default(),
        &dir.path().join("p.mp4"),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains(".gif") && e.to_string().contains(".png"),
        "{e}"
    );
    let tiny = RenderOptions {
        cell_width: 8,
        ..RenderOptions::default()
    };
    assert!(render::write_preview(&[Panel::new(&good)], &tiny, &path).is_err());
    let fast = RenderOptions {
        fps: Some(100.0),
        ..RenderOptions::default()
    };
    let e = render::write_preview(&[Panel::new(&good)], &fast, &path).unwrap_err();
    assert!(e.to_string().contains("at most 50"), "{e}");
    assert!(render::write_preview(&[], &RenderOptions::default(), &path).is_err());
}

#[test]
fn input_output_preview_writes_both_panels_for_a_limited_time() {
    let dir = tempfile::tempdir().unwrap();
    let input = rs::walk_clip("walk.bvh", 3.0, 30.0, 0.3);
    let output = rs::tagged(rs::walk_clip("walk.bvh", 3.0, 30.0, 0.6), "happy", 1.0);
    let path = dir.path().join("io.gif");
    let s = render::write_input_output_preview(&input, &output, &path, Some(1.0)).unwrap();
    assert_eq!((s.panels, s.width), (2, 640));
    let g = rs::decode_gif(&path, &[]);
    assert_eq!(
        g.delays.len(),
        31,
        "1 s at 30 fps: frames at 0, 1/30, ..., 1 s"
    );
    let png = dir.path().join("io.png");
    let s = render::write_input_output_preview(&input, &output, &png, None).unwrap();
    assert_eq!(rs::decode_png(&png).0, s.width);
}

mod never_panics {
    use super::*;
    use moodcast::render::animate_gif_to;
    use moodcast::skeleton::{Body, Joint, Skeleton, TrackingState};
    use proptest::prelude::*;

    fn coordinate() -> impl Strategy<Value = f64> {
        prop_oneof![
            8 => -3.0f64..3.0,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => prop_oneof![Just(1e12), Just(-1e12), Just(0.0)],
        ]
    }

    fn joint() -> impl Strategy<Value = Joint> {
        (coordinate(), coordinate(), coordinate(), 0u8..3).prop_map(|(x, y, z, s)| Joint {
            position: DVec3::new(x, y, z),
            orientation: None,
            confidence: 1.0,
            state: match s {
                0 => TrackingState::NotTracked,
                1 => TrackingState::Inferred,
                _ => TrackingState::Tracked,
            },
        })
    }

    fn frame() -> impl Strategy<Value = Frame> {
        (
            -1_000_000i64..5_000_000,
            prop::collection::vec(prop::collection::vec(joint(), 0..30), 0..3),
        )
            .prop_map(|(t, bodies)| Frame {
                time_us: t,
                bodies: bodies
                    .into_iter()
                    .enumerate()
                    .map(|(i, joints)| Body {
                        id: i as u32,
                        joints,
                    })
                    .collect(),
                ..Frame::default()
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Any frames (NaN, huge or missing joints, unsorted times, any rate) after one
        /// drawable frame give a GIF of at least one frame and a contact sheet, never a
        /// panic.
        #[test]
        fn any_clip_renders(
            mut frames in prop::collection::vec(frame(), 0..8),
            sorted in any::<bool>(),
            rate in prop_oneof![Just(30.0), Just(0.0), Just(f64::NAN), 1.0f64..240.0],
        ) {
            if sorted {
                frames.sort_by_key(|f| f.time_us);
            }
            frames.insert(0, rs::frame(0, 30.0, &rs::t_pose(DVec3::new(0.0, 0.95, 2.5))));
            let clip = Clip { skeleton: Skeleton::kinect_v2_arc(), frames, rate_hz: rate, source: "random".into() };
            let opts = RenderOptions { cell_width: 120, cell_height: 180, seconds: Some(0.5), ..RenderOptions::default() };
            let mut out = Vec::new();
            let s = animate_gif_to(&[Panel::new(&clip)], &opts, &mut out, "mem.gif");
            prop_assert!(s.is_ok(), "{:?}", s.err());
            let s = s.unwrap();
            let d = gif::DecodeOptions::new().read_info(out.as_slice()).unwrap();
            prop_assert_eq!(d.width() as u32, s.width);
            prop_assert!(s.frames >= 1);
            let mut png = Vec::new();
            let sheet = RenderOptions { key_frames: 2, ..RenderOptions::sheet() };
            let r = render::contact_sheet_png_to(&[Panel::new(&clip)], &sheet, &mut png, "mem.png");
            prop_assert!(r.is_ok(), "{:?}", r.err());
        }
    }
}
