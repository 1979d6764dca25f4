//! Calibrate and recentre, live, on the recording that keeps a wrong floor: Rec01 (Kinect
//! tracks a few low feet at the start, ~0.6 m below the pelvis, then infers the legs 0.8 m
//! down), streamed in real time ×4 to a VMC and a VRChat receiver (python-osc) and to
//! `--out`; `/moodcast/calibrate` is sent on the control port while the performer stands,
//! then `/moodcast/recentre`. After the calibration's fade, the VMC Hips height, the
//! VRChat hip tracker's height and the root height of a BVH written from the frames as
//! sent match the standing pose (the input's pelvis above its feet) within 2 cm; after
//! the recentre's, the hips are at the origin within 1 cm; and no frame moves the pelvis
//! more than the cross-fade allows beyond the input's own step.

mod avatars_support;

use avatars_support::*;
use glam::DVec3;
use moodcast::formats::bvh_write::{BvhWriteOptions, write_file};
use moodcast::formats::{ReadOptions, read_clip};
use moodcast::post::calibration::FADE_S;
use moodcast::skeleton::{Clip, KinectJoint as K};
use std::process::Stdio;
use std::time::Duration;

fn joint(clip: &Clip, f: usize, k: K) -> Option<DVec3> {
    let b = clip.frames[f].bodies.first()?;
    Some(b.joints[clip.skeleton.kinect_index(k)?].position)
}

fn send(port: u16, addr: &str) {
    let bytes = rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
        addr: addr.into(),
        args: vec![],
    }))
    .unwrap();
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.send_to(&bytes, ("127.0.0.1", port)).unwrap();
}

/// The first frame from which the sent pelvis differs from the input's along `axis`
/// (0 x, 1 y), at or after frame `from`.
fn first_changed(input: &Clip, sent: &Clip, from: usize, axis: usize) -> usize {
    (from..sent.frames.len())
        .find(|&f| {
            let (a, b) = (joint(input, f, K::SpineBase), joint(sent, f, K::SpineBase));
            matches!((a, b), (Some(a), Some(b)) if (a[axis] - b[axis]).abs() > 1e-6)
        })
        .expect("the calibration or recentre changed the frames")
}

/// The first frame at least the fade after frame `start`.
fn after_fade(clip: &Clip, start: usize) -> usize {
    let t = clip.frames[start].time_us + (FADE_S * 1e6) as i64;
    (start..clip.frames.len())
        .find(|&f| clip.frames[f].time_us >= t)
        .unwrap()
}

#[test]
fn calibrate_then_recentre_on_a_seated_recording() {
    if require_python_osc().is_none() {
        return;
    }
    let (vmc, vrchat) = (Listener::start(0), Listener::start(0));
    let dir = tempfile::tempdir().unwrap();
    let sent_path = dir.path().join("sent.mcr");
    let control = free_port();
    let source = fixture("kinect-v2/Rec01_joints.csv");
    let child = moodcast()
        .args(["stream", "--no-status", "--speed", "4", "--source"])
        .arg(&source)
        .args(["--control-port", &control.to_string()])
        .args(["--osc", &format!("127.0.0.1:{},vmc", vmc.port)])
        .args(["--osc", &format!("127.0.0.1:{},vrchat", vrchat.port)])
        .arg("--out")
        .arg(&sent_path)
        .arg("--calibration")
        .arg(dir.path().join("kept.json"))
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Into the steady part (frames 40..290 at ×4: 0.3 s to 2.4 s), then calibrate; the
    // calibration takes 1 s of frames (0.25 s here) and fades over 0.5 s (0.125 s).
    std::thread::sleep(Duration::from_millis(900));
    send(control, "/moodcast/calibrate");
    std::thread::sleep(Duration::from_millis(700));
    send(control, "/moodcast/recentre");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("calibrate: body"), "{stderr}");
    let vmc_frames = vmc_frames(&vmc.collect(Duration::from_millis(1500), Duration::from_secs(60)));
    let vrchat_hips: Vec<DVec3> = vrchat
        .collect(Duration::from_millis(1500), Duration::from_secs(60))
        .iter()
        .filter(|m| m.addr == "/tracking/trackers/1/position")
        .map(|m| DVec3::new(m.f(0), m.f(1), m.f(2)))
        .collect();
    let (sent, _) = read_clip(&sent_path, &ReadOptions::default()).unwrap();
    // The same stream without the commands (the stage's delay and glitch filter alike).
    let reference = dir.path().join("reference.mcr");
    stream(&[
        "--speed",
        "0",
        "--source",
        source.to_str().unwrap(),
        "--control-port",
        &free_port().to_string(),
        "--out",
        reference.to_str().unwrap(),
    ]);
    let (input, _) = read_clip(&reference, &ReadOptions::default()).unwrap();
    assert_eq!(sent.frames.len(), input.frames.len());
    assert!(
        vmc_frames.len() > sent.frames.len(),
        "VMC sends every frame and an end"
    );
    assert_eq!(vrchat_hips.len(), sent.frames.len());

    let lifted = first_changed(&input, &sent, 0, 1);
    // The standing pose: the tracker's pelvis above its lowest foot (tracked or
    // inferred), over the second the calibration measured (the fade starts at its end).
    let (raw, _) = read_clip(&source, &ReadOptions::default()).unwrap();
    let t_end = sent.frames[lifted].time_us;
    let mut standing: Vec<f64> = (0..raw.frames.len())
        .filter(|&f| (t_end - 1_000_000..t_end).contains(&raw.frames[f].time_us))
        .filter_map(|f| {
            let p = joint(&raw, f, K::SpineBase)?;
            let low = [K::FootLeft, K::FootRight, K::AnkleLeft, K::AnkleRight]
                .iter()
                .filter_map(|&k| joint(&raw, f, k).map(|q| q.y))
                .fold(f64::INFINITY, f64::min);
            Some(p.y - low)
        })
        .collect();
    assert!(standing.len() >= 20, "{}", standing.len());
    let standing = percentile(&mut standing, 0.5);
    let calibrated = after_fade(&sent, lifted);
    let moved = first_changed(&input, &sent, calibrated, 0);
    let centred = after_fade(&sent, moved);
    assert!(
        (40..290).contains(&lifted) && centred < 300,
        "calibrated at frame {lifted}, recentred at {moved}"
    );
    let vmc_hips = |f: usize| vmc_frames[f].bone("Hips").unwrap().0.y;
    let bvh_path = dir.path().join("sent.bvh");
    let options = BvhWriteOptions {
        keep_height: true,
        ..BvhWriteOptions::default()
    };
    write_file(&bvh_path, &sent, &options).unwrap();
    let (bvh, _) = read_clip(&bvh_path, &ReadOptions::default()).unwrap();
    let hips = bvh.skeleton.index_of("Hips").unwrap();
    let bvh_root = |t_us: i64| {
        let f = bvh.frames.iter().position(|fr| fr.time_us >= t_us).unwrap();
        bvh.frames[f].bodies[0].joints[hips].position.y
    };
    let before = (vmc_hips(lifted - 1), vrchat_hips[lifted - 1].y);
    let t_cal = sent.frames[calibrated].time_us;
    let after = (
        vmc_hips(calibrated),
        vrchat_hips[calibrated].y,
        bvh_root(t_cal),
    );
    eprintln!(
        "standing pose: hips {standing:.3} m above the feet; before the calibration VMC Hips {:.3}, VRChat hip {:.3}; after it VMC Hips {:.3}, VRChat hip {:.3}, BVH root {:.3} (calibrated at frame {lifted}, faded by {calibrated})",
        before.0, before.1, after.0, after.1, after.2
    );
    for (what, h) in [
        ("VMC Hips", after.0),
        ("VRChat hip", after.1),
        ("BVH root", after.2),
    ] {
        assert!(
            (h - standing).abs() < 0.02,
            "{what} {h:.3} vs {standing:.3}"
        );
    }

    // Recentre: the hips at the origin.
    let p = joint(&sent, centred, K::SpineBase).unwrap();
    let vmc_root = vmc_frames[centred].root;
    let vr = vrchat_hips[centred];
    eprintln!(
        "after the recentre (frame {moved}, faded by {centred}): sent pelvis x {:.4} z {:.4}, VMC root x {:.4} z {:.4}, VRChat hip x {:.4} z {:.4}",
        p.x, p.z, vmc_root.x, vmc_root.z, vr.x, vr.z
    );
    for (what, x, z) in [
        ("sent pelvis", p.x, p.z),
        ("VMC root", vmc_root.x, vmc_root.z),
        ("VRChat hip", vr.x, vr.z),
    ] {
        assert!(x.hypot(z) < 0.01, "{what} at ({x:.4}, {z:.4})");
    }

    // No jump: within each fade, a frame's pelvis step beyond the input's own is at most
    // what a smoothstep fade of the whole change allows (1.5 × change × dt / fade);
    // outside them, none.
    let offset =
        |f: usize| joint(&sent, f, K::SpineBase).unwrap() - joint(&input, f, K::SpineBase).unwrap();
    let fades = [
        (
            lifted,
            calibrated,
            (offset(calibrated) - offset(lifted - 1)).length(),
        ),
        (
            moved,
            centred,
            (offset(centred) - offset(moved - 1)).length(),
        ),
    ];
    let mut worst = 0.0f64;
    for f in 1..sent.frames.len() {
        let (Some(a0), Some(a1), Some(b0), Some(b1)) = (
            joint(&input, f - 1, K::SpineBase),
            joint(&input, f, K::SpineBase),
            joint(&sent, f - 1, K::SpineBase),
            joint(&sent, f, K::SpineBase),
        ) else {
            continue;
        };
        let extra = ((b1 - b0) - (a1 - a0)).length();
        let dt = (sent.frames[f].time_us - sent.frames[f - 1].time_us) as f64 / 1e6;
        let allowed = fades
            .iter()
            .filter(|(from, to, _)| (*from..=*to).contains(&f))
            .map(|(_, _, change)| 1.5 * change * dt / FADE_S + 1e-6)
            .fold(1e-6, f64::max);
        worst = worst.max(extra / allowed);
    }
    eprintln!(
        "fades: lift {:.3} m over frames {lifted}..{calibrated}, shift {:.3} m over {moved}..{centred}; largest pelvis step beyond the input's: {:.0}% of what the fade allows",
        fades[0].2,
        fades[1].2,
        worst * 100.0
    );
    assert!(worst <= 1.0, "{worst}");
    // The calibration was kept (atomically: a whole JSON file), and the next start
    // begins with it: floor at 0 and hips at the origin from the first frame.
    let kept: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("kept.json")).unwrap())
            .unwrap();
    let k = &kept["calibration"];
    eprintln!("kept: {k}");
    assert!(
        (k["hip_height_m"].as_f64().unwrap() - standing).abs() < 0.01,
        "{kept}"
    );
    assert!(k["shift"].is_array(), "{kept}");
    let again = Listener::start(0);
    let next = dir.path().join("next.mcr");
    stream(&[
        "--speed",
        "0",
        "--source",
        source.to_str().unwrap(),
        "--control-port",
        "0",
        "--calibration",
        dir.path().join("kept.json").to_str().unwrap(),
        "--osc",
        &format!("127.0.0.1:{},vmc", again.port),
        "--out",
        next.to_str().unwrap(),
    ]);
    let first = avatars_support::vmc_frames(
        &again.collect(Duration::from_millis(1500), Duration::from_secs(60)),
    );
    let (next, _) = read_clip(&next, &ReadOptions::default()).unwrap();
    // Frame 150: where the performer stood at the recentre (at frame 0 they were 0.3 m
    // nearer the sensor and 13 cm lower).
    let f = 150;
    let p0 = joint(&next, f, K::SpineBase).unwrap();
    let h0 = first[f].bone("Hips").unwrap().0.y;
    eprintln!(
        "next start with the kept calibration, frame {f}: VMC Hips {h0:.3}, sent pelvis ({:.3}, {:.3}, {:.3})",
        p0.x, p0.y, p0.z
    );
    assert!(
        (h0 - standing).abs() < 0.02 && (p0.y - standing).abs() < 0.05,
        "{h0} {p0}"
    );
    assert!(p0.x.hypot(p0.z) < 0.1, "{p0}");

    // And the VMC Hips height moves smoothly through the calibration.
    let steps: f64 = (lifted..calibrated + 2)
        .map(|f| (vmc_hips(f) - vmc_hips(f - 1)).abs())
        .fold(0.0, f64::max);
    eprintln!("largest VMC Hips height step through the calibration: {steps:.4} m");
    assert!(steps < 0.1, "{steps}");
}
