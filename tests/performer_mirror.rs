//! `--mirror` on Ges01 (a right-hand wave), every schema, as python-osc decodes it: each
//! joint of the mirrored stream is the unmirrored stream's twin (left for right) with x
//! negated, within 1 mm (and each rotation the twin's mirrored, within 0.1°), and the VMC
//! LeftHand does the wave that RightHand did.

mod avatars_support;

use avatars_support::*;
use glam::{DQuat, DVec3};
use std::collections::BTreeMap;
use std::time::Duration;

/// One frame's named values (positions, or rotations as a quaternion's xyzw).
type Frame = BTreeMap<String, Vec<f64>>;

/// The messages of one run of `schema` (with `extra` options), `--mirror` or not.
fn run(schema: &str, extra: &str, mirror: bool) -> Vec<Got> {
    let listener = Listener::start(0);
    let target = format!("127.0.0.1:{},{schema}{extra}", listener.port);
    let source = fixture("kinect-v2/Ges01_wavehand.csv");
    let mut args = vec![
        "--source",
        source.to_str().unwrap(),
        "--speed",
        "0",
        "--control-port",
        "0",
        "--osc",
        &target,
    ];
    if mirror {
        args.push("--mirror");
    }
    stream(&args);
    listener.collect(Duration::from_millis(1500), Duration::from_secs(60))
}

/// Groups `(name, values)` into frames: a frame ends where a name comes again.
fn frames(items: impl Iterator<Item = (String, Vec<f64>)>) -> Vec<Frame> {
    let mut out: Vec<Frame> = vec![Frame::new()];
    for (name, values) in items {
        if out.last().unwrap().contains_key(&name) {
            out.push(Frame::new());
        }
        out.last_mut().unwrap().insert(name, values);
    }
    out.retain(|f| !f.is_empty());
    out
}

fn floats(m: &Got, from: usize) -> Vec<f64> {
    (from..m.args.len())
        .filter_map(|i| m.args[i].as_f64())
        .collect()
}

/// The name on the other side in each schema's spelling.
fn twin(name: &str) -> String {
    for (a, b) in [
        ("Left", "Right"),
        ("Right", "Left"),
        ("l_", "r_"),
        ("r_", "l_"),
    ] {
        if name.contains(a) {
            return name.replacen(a, b, 1);
        }
    }
    // VRChat's trackers: 3/4 feet, 5/6 knees, 7/8 elbows.
    match name {
        "3" => "4",
        "4" => "3",
        "5" => "6",
        "6" => "5",
        "7" => "8",
        "8" => "7",
        n => n,
    }
    .to_string()
}

/// The largest difference between the mirrored run and its twin in the plain run, with
/// `mirror` the value in the mirror (x negated for a position).
fn worst(plain: &[Frame], mirrored: &[Frame], mirror: impl Fn(&[f64]) -> Vec<f64>) -> f64 {
    assert_eq!(plain.len(), mirrored.len());
    assert!(plain.len() > 100, "{} frames", plain.len());
    let mut worst = 0.0f64;
    for (p, m) in plain.iter().zip(mirrored) {
        assert_eq!(p.len(), m.len());
        for (name, values) in m {
            let want = mirror(&p[&twin(name)]);
            for (a, b) in values.iter().zip(&want) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    worst
}

fn negate_x(v: &[f64]) -> Vec<f64> {
    let mut v = v.to_vec();
    v[0] = -v[0];
    v
}

#[test]
fn every_schema_mirrors_each_joint_onto_its_twin() {
    if require_python_osc().is_none() {
        return;
    }
    let positions = |msgs: &[Got], addr: &str, name_at: usize, from: usize, to: usize| {
        frames(
            msgs.iter()
                .filter(|m| m.addr == addr)
                .map(|m| (m.s(name_at).to_string(), floats(m, from)[..to].to_vec())),
        )
    };
    // Native and OSCeleton (metres): joint positions by name.
    for (schema, extra, addr, name_at, from) in [
        ("moodcast", "", "/moodcast/joint", 1, 2),
        ("osceleton", ",osceleton.units=metres", "/joint", 0, 2),
    ] {
        let (p, m) = (run(schema, extra, false), run(schema, extra, true));
        let w = worst(
            &positions(&p, addr, name_at, from, 3),
            &positions(&m, addr, name_at, from, 3),
            negate_x,
        );
        eprintln!("{schema}: worst joint {:.6} m from its twin mirrored", w);
        assert!(w < 1e-3, "{schema}: {w}");
    }
    // NI mate: the address is the joint.
    let nimate = |msgs: &[Got]| {
        frames(msgs.iter().filter(|m| m.addr != "/NI_mate_sync").map(|m| {
            (
                m.addr.trim_start_matches('/').to_string(),
                floats(m, 0)[..3].to_vec(),
            )
        }))
    };
    let extra = ",nimate.slash=true";
    let w = worst(
        &nimate(&run("nimate", extra, false)),
        &nimate(&run("nimate", extra, true)),
        negate_x,
    );
    eprintln!("nimate: worst joint {w:.6} m from its twin mirrored");
    assert!(w < 1e-3, "nimate: {w}");
    // VRChat: tracker positions (x negated) and rotations (Unity Euler degrees: y and z
    // negated).
    let trackers = ",vrchat.trackers=[\"hip\",\"chest\",\"left_foot\",\"right_foot\",\"left_knee\",\"right_knee\",\"left_elbow\",\"right_elbow\",\"head\"],vrchat.legs=follow";
    let (p, m) = (
        run("vrchat", trackers, false),
        run("vrchat", trackers, true),
    );
    let tracker = |msgs: &[Got], what: &str| {
        frames(msgs.iter().filter_map(|m| {
            let n = m
                .addr
                .strip_prefix("/tracking/trackers/")?
                .strip_suffix(what)?;
            Some((n.to_string(), floats(m, 0)))
        }))
    };
    let w = worst(
        &tracker(&p, "/position"),
        &tracker(&m, "/position"),
        negate_x,
    );
    // Degrees compared on the circle: the mirrored run's, minus its twin's mirrored.
    let (rp, rm) = (tracker(&p, "/rotation"), tracker(&m, "/rotation"));
    assert_eq!(rp.len(), rm.len());
    let mut wr = 0.0f64;
    for (fp, fm) in rp.iter().zip(&rm) {
        for (name, e) in fm {
            let t = &fp[&twin(name)];
            for (i, (a, b)) in e.iter().zip(t).enumerate() {
                let want = if i == 0 { *b } else { -b };
                wr = wr.max(((a - want + 180.0).rem_euclid(360.0) - 180.0).abs());
            }
        }
    }
    eprintln!("vrchat: worst tracker {w:.6} m, rotation {wr:.4}° from its twin mirrored");
    assert!(w < 1e-3, "vrchat: {w}");
    assert!(wr < 0.1, "vrchat rotation: {wr}");
}

#[test]
fn vmc_mirrored_the_left_hand_waves() {
    if require_python_osc().is_none() {
        return;
    }
    let (plain, _) = stream_vmc("kinect-v2/Ges01_wavehand.csv", "neutral", "");
    let (mirrored, _) = stream_vmc_mirrored();
    assert_eq!(plain.len(), mirrored.len());
    let (mut worst_p, mut worst_q) = (0.0f64, 0.0f64);
    for (p, m) in plain.iter().zip(&mirrored) {
        for (name, pos, q) in &m.bones {
            let (tp, tq) = p.bone(&twin(name)).unwrap();
            worst_p = worst_p.max((*pos - DVec3::new(-tp.x, tp.y, tp.z)).length());
            let want = DQuat::from_xyzw(tq.x, -tq.y, -tq.z, tq.w);
            worst_q = worst_q.max(q.angle_between(want).to_degrees());
        }
        worst_p = worst_p.max((m.root - DVec3::new(-p.root.x, p.root.y, p.root.z)).length());
    }
    // The wave: how far each hand turns over the clip.
    let range = |frames: &[VmcFrame], bone: &str| {
        let first = frames[0].bone(bone).unwrap().1;
        frames
            .iter()
            .map(|f| f.bone(bone).unwrap().1.angle_between(first).to_degrees())
            .fold(0.0f64, f64::max)
    };
    let arm = |frames: &[VmcFrame], side: &str| range(frames, &format!("{side}LowerArm"));
    eprintln!(
        "vmc: worst bone position {worst_p:.6} m, rotation {worst_q:.4}° from its twin mirrored; lower arm turns: plain left {:.0}° right {:.0}°, mirrored left {:.0}° right {:.0}°",
        arm(&plain, "Left"),
        arm(&plain, "Right"),
        arm(&mirrored, "Left"),
        arm(&mirrored, "Right")
    );
    assert!(worst_p < 1e-3 && worst_q < 0.1, "{worst_p} {worst_q}");
    assert!(arm(&mirrored, "Left") > 2.0 * arm(&mirrored, "Right"));
    assert!((arm(&mirrored, "Left") - arm(&plain, "Right")).abs() < 0.1);
}

/// `stream_vmc` with `--mirror`.
fn stream_vmc_mirrored() -> (Vec<VmcFrame>, ()) {
    let listener = Listener::start(0);
    let source = fixture("kinect-v2/Ges01_wavehand.csv");
    stream(&[
        "--source",
        source.to_str().unwrap(),
        "--speed",
        "0",
        "--emotion",
        "neutral",
        "--control-port",
        "0",
        "--mirror",
        "--osc",
        &format!("127.0.0.1:{},vmc", listener.port),
    ]);
    let mut frames =
        vmc_frames(&listener.collect(Duration::from_millis(1500), Duration::from_secs(60)));
    frames.pop();
    (frames, ())
}
