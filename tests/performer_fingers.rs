//! VMC finger bones from HandTip and Thumb (`vmc.fingers = true`) on Ges01, a right-hand
//! wave whose hand Kinect sees closing and opening: vmcp (PyPI, the Python VMC protocol
//! library) decodes every one of the 30 finger bones (`LeftThumbProximal` …
//! `RightLittleDistal`: valid HumanBodyBones names) with unit quaternions, and, read with
//! python-osc frame by frame, each finger's curl reaches the hand's state within 5 frames
//! of the state changing in the input (the tip within 4.5 cm of the hand's centre closes
//! it, beyond 6 cm it opens), and stays there while the state holds.

mod avatars_support;
mod osc_support;

use avatars_support::{Listener, fixture, require_python_osc, stream, vmc_frames};
use moodcast::formats::{ReadOptions, read_clip};
use moodcast::skeleton::{KinectJoint as K, TrackingState};
use std::time::Duration;

/// The right hand's state in each input frame, by the rule the module documents.
fn expected_closed(source: &std::path::Path) -> Vec<bool> {
    let (clip, _) = read_clip(source, &ReadOptions::default()).unwrap();
    let (hand, tip) = (
        clip.skeleton.kinect_index(K::HandRight).unwrap(),
        clip.skeleton.kinect_index(K::HandTipRight).unwrap(),
    );
    let mut closed = false;
    clip.frames
        .iter()
        .map(|f| {
            let b = &f.bodies[0];
            let (h, t) = (&b.joints[hand], &b.joints[tip]);
            if h.state == TrackingState::Tracked && t.state == TrackingState::Tracked {
                let d = (t.position - h.position).length();
                closed = if closed { d <= 0.06 } else { d < 0.045 };
            }
            closed
        })
        .collect()
}

#[test]
fn vmcp_decodes_thirty_finger_bones_as_unit_quaternions() {
    let ok = osc_support::have_python_module("vmcp") && osc_support::have_python_module("osc4py3");
    if osc_support::require("vmcp with osc4py3", ok, "pip install 'vmcp[osc4py3]'").is_none() {
        return;
    }
    let mut peer = osc_support::vmcp_peer();
    let port = peer.port;
    let source = fixture("kinect-v2/Ges01_wavehand.csv");
    stream(&[
        "--source",
        source.to_str().unwrap(),
        "--speed",
        "4",
        "--control-port",
        "0",
        "--osc",
        &format!("127.0.0.1:{port},vmc,vmc.fingers=true"),
    ]);
    std::thread::sleep(Duration::from_millis(500));
    let events = osc_support::json_lines(&peer.stop());
    let fingers: Vec<&serde_json::Value> = events
        .iter()
        .filter(|e| e["kind"] == "BoneTransformEvent")
        .filter(|e| {
            let b = e["bone"].as_str().unwrap_or("");
            ["Thumb", "Index", "Middle", "Ring", "Little"]
                .iter()
                .any(|f| b.contains(f))
        })
        .collect();
    let names: std::collections::BTreeSet<&str> = fingers
        .iter()
        .map(|e| e["bone"].as_str().unwrap())
        .collect();
    let worst = fingers
        .iter()
        .map(|e| {
            let q: Vec<f64> = e["q"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            (q.iter().map(|c| c * c).sum::<f64>().sqrt() - 1.0).abs()
        })
        .fold(0.0f64, f64::max);
    eprintln!(
        "vmcp: {} finger bone events, {} names ({} … {}), worst |q| - 1 = {worst:.2e}",
        fingers.len(),
        names.len(),
        names.first().unwrap(),
        names.last().unwrap()
    );
    assert_eq!(names.len(), 30, "{names:?}");
    assert!(names.contains("LeftThumbProximal") && names.contains("RightLittleDistal"));
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn the_curls_follow_the_hand_within_five_frames() {
    if require_python_osc().is_none() {
        return;
    }
    let source = fixture("kinect-v2/Ges01_wavehand.csv");
    let listener = Listener::start(0);
    stream(&[
        "--source",
        source.to_str().unwrap(),
        "--speed",
        "0",
        "--control-port",
        "0",
        "--osc",
        &format!("127.0.0.1:{},vmc,vmc.fingers=true", listener.port),
    ]);
    let mut frames =
        vmc_frames(&listener.collect(Duration::from_millis(1500), Duration::from_secs(60)));
    frames.pop(); // the end
    let want = expected_closed(&source);
    assert_eq!(frames.len(), want.len());
    // The curl of each right finger: its intermediate segment's bend over the closed one.
    let curl = |f: &avatars_support::VmcFrame, finger: &str, closed_deg: f64| {
        let q = f.bone(&format!("Right{finger}Intermediate")).unwrap().1;
        q.angle_between(glam::DQuat::IDENTITY).to_degrees() / closed_deg
    };
    let (mut changes, mut worst_late, mut worst_steady) = (0, 0usize, 0.0f64);
    for (k, f) in frames.iter().enumerate() {
        let target = if want[k] { 1.0 } else { 0.0 };
        let last_change = (0..=k)
            .rev()
            .find(|&j| j == 0 || want[j] != want[j - 1])
            .unwrap();
        if k > 0 && want[k] != want[k - 1] {
            changes += 1;
        }
        for (finger, closed_deg) in [("Index", 95.0), ("Little", 95.0), ("Thumb", 30.0)] {
            let off = (curl(f, finger, closed_deg) - target).abs();
            if k - last_change >= 4 {
                worst_steady = worst_steady.max(off);
            } else if off > 0.01 {
                worst_late = worst_late.max(k - last_change + 1);
            }
        }
    }
    eprintln!(
        "right hand: {changes} state changes in the input; the curls are off the state for at most {worst_late} frames after a change (at it from the {}th frame on; within 5), and hold it within {worst_steady:.4} of the curl",
        worst_late + 1
    );
    assert!(changes >= 2, "{changes}");
    assert!(worst_late <= 5, "{worst_late}");
    assert!(worst_steady < 0.01, "{worst_steady}");
}

/// One `/bodies/{id}/hands/{side} s state s High` message.
fn hand_message(id: u64, side: &str, state: &str) -> Vec<u8> {
    rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
        addr: format!("/bodies/{id}/hands/{side}"),
        args: vec![
            rosc::OscType::String(state.into()),
            rosc::OscType::String("High".into()),
        ],
    }))
    .unwrap()
}

/// KinectV2-OSC's own hand states (the test sends them, with the joints of an open hand):
/// open, then the left hand lasso and the right closed, then open again; the VMC fingers
/// follow each, reaching it within 5 frames of starting to move.
#[test]
fn kinect_v2_osc_hand_states_curl_the_vmc_fingers() {
    if require_python_osc().is_none() {
        return;
    }
    let listener = Listener::start(0);
    let native = Listener::start(0);
    let input = avatars_support::free_port();
    let mut child = avatars_support::spawn_stream(&[
        "--source",
        &format!("osc:{input}"),
        "--osc",
        &format!("127.0.0.1:{},vmc,vmc.fingers=true", listener.port),
        "--osc",
        &format!("127.0.0.1:{},moodcast", native.port),
    ]);
    std::thread::sleep(Duration::from_millis(500));
    let (clip, _) = read_clip(
        &fixture("kinect-v2/Ges01_wavehand.csv"),
        &ReadOptions::default(),
    )
    .unwrap();
    let joints = clip.frames[0].bodies[0].joints.clone();
    let sender = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let phase = |k: usize| match k {
        0..40 => ("Open", "Open"),
        40..90 => ("Lasso", "Closed"),
        _ => ("Open", "Open"),
    };
    for k in 0..140 {
        let (left, right) = phase(k);
        let _ = sender.send_to(
            &avatars_support::kinect_osc_frame(7, &joints),
            ("127.0.0.1", input),
        );
        let _ = sender.send_to(&hand_message(7, "Left", left), ("127.0.0.1", input));
        let _ = sender.send_to(&hand_message(7, "Right", right), ("127.0.0.1", input));
        std::thread::sleep(Duration::from_micros(33_333));
    }
    avatars_support::interrupt(&mut child);
    let frames: Vec<_> =
        vmc_frames(&listener.collect(Duration::from_millis(1500), Duration::from_secs(60)))
            .into_iter()
            .filter(|f| !f.bones.is_empty())
            .collect();
    let curl = |f: &avatars_support::VmcFrame, bone: &str| {
        let q = f.bone(bone).unwrap().1;
        q.angle_between(glam::DQuat::IDENTITY).to_degrees() / 95.0
    };
    let series = |bone: &str| frames.iter().map(|f| curl(f, bone)).collect::<Vec<f64>>();
    let (right, left_index, left_ring) = (
        series("RightIndexIntermediate"),
        series("LeftIndexIntermediate"),
        series("LeftRingIntermediate"),
    );
    // Where the right hand starts closing and opening, and how long each takes.
    let rise = right
        .iter()
        .position(|c| *c > 0.01)
        .expect("the right hand never closed");
    let full = rise
        + right[rise..]
            .iter()
            .position(|c| (*c - 1.0).abs() < 0.01)
            .unwrap();
    let fall = full + right[full..].iter().position(|c| *c < 0.99).unwrap();
    let open = fall + right[fall..].iter().position(|c| *c < 0.01).unwrap();
    eprintln!(
        "KinectV2-OSC hand states: {} VMC frames; the right hand closes from frame {rise} (sent at 40), fully by {full}, opens from {fall} (sent at 90), fully by {open}; left index {:.2}, left ring {:.2} in the lasso",
        frames.len(),
        left_index[full + 5],
        left_ring[full + 5]
    );
    assert!(
        (30..=50).contains(&rise) && (80..=100).contains(&fall),
        "{rise} {fall}"
    );
    assert!(
        full - rise < 5 && open - fall < 5,
        "{rise} {full} {fall} {open}"
    );
    assert!(left_index[full + 5] < 0.01 && (left_ring[full + 5] - 1.0).abs() < 0.01);
    assert!(right[frames.len() - 1] < 0.01);
    // The native schema carries the states the source reported.
    let hands: Vec<(String, String)> = native
        .collect(Duration::from_millis(1500), Duration::from_secs(60))
        .iter()
        .filter(|m| m.addr == "/moodcast/hand")
        .map(|m| (m.s(1).to_string(), m.s(2).to_string()))
        .collect();
    let count = |side: &str, state: &str| {
        hands
            .iter()
            .filter(|(a, b)| a == side && b == state)
            .count()
    };
    eprintln!(
        "native /moodcast/hand: Right Closed {}, Left Lasso {}, Right Open {}",
        count("Right", "Closed"),
        count("Left", "Lasso"),
        count("Right", "Open")
    );
    assert!(
        count("Right", "Closed") >= 40 && count("Left", "Lasso") >= 40,
        "{hands:?}"
    );
    assert!(count("Right", "Open") >= 60);
}
