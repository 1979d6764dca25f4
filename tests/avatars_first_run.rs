//! A first run and skeletons without a head, as a user meets them: `stream --help`
//! teaches the `--osc` form and each schema's port; a plain pass-through (no --emotion,
//! the control port on as by default, here from a config file) answers an `oscsend` with
//! a warning that says how to start instead of ignoring it silently; and a Bandai BVH (whose skeleton has no head-top joint) still gives
//! OSCeleton consumers a `head` (derived, warned about once) and VRChat a head tracker,
//! every frame, as python-osc receives them.

mod avatars_support;
mod osc_support;

use avatars_support::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn stream_help_shows_the_osc_form_and_every_schemas_port() {
    let out = moodcast().args(["stream", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for want in [
        "HOST[:PORT][,SCHEMA][,KEY=VALUE]",
        "moodcast 9010",
        "osceleton 7110",
        "vmc 39539",
        "vrchat 9000",
        "nimate 7000",
        "announce_s",
        "--osc 127.0.0.1,vmc,max_rate_hz=60,vmc.legs=rest",
        "any case",
        "a control command gets a warning",
    ] {
        assert!(help.contains(want), "stream --help lacks {want:?}:\n{help}");
    }
}

#[test]
fn a_command_to_a_plain_pass_through_is_answered_with_a_warning() {
    if require_python_osc().is_none()
        || osc_support::require(
            "oscsend",
            osc_support::have_oscdump(),
            "apt install liblo-tools",
        )
        .is_none()
    {
        return;
    }
    let listener = Listener::start(0);
    let control = free_port();
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("first-run.toml");
    std::fs::write(&config, format!("[control]\nport = {control}\n")).unwrap();
    let source = fixture("kinect-v2/Ges01_wavehand.csv");
    let mut child = moodcast()
        .arg("--config")
        .arg(&config)
        .args([
            "stream",
            "--source",
            source.to_str().unwrap(),
            "--loop",
            "--no-status",
        ])
        .args(["--osc", &format!("127.0.0.1:{}", listener.port)])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let sent = Command::new("oscsend")
        .args([
            "localhost",
            &control.to_string(),
            "/moodcast/emotion",
            "s",
            "angry",
        ])
        .status()
        .unwrap();
    assert!(sent.success());
    std::thread::sleep(Duration::from_millis(1500));
    let msgs = listener.collect(Duration::from_millis(300), Duration::from_millis(300));
    // SAFETY: kill(2) on the pid of a child this test started and has not reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let end = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < end, "moodcast did not stop on SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    let styles: Vec<&str> = msgs
        .iter()
        .filter(|m| m.addr == "/moodcast/style")
        .map(|m| m.s(0))
        .collect();
    let warning = stderr
        .lines()
        .find(|l| l.contains("ignored: this stream is a plain pass-through"));
    eprintln!(
        "plain pass-through, control port from the config: {} frames, all neutral: {}; {warning:?}",
        styles.len(),
        styles.iter().all(|s| *s == "neutral")
    );
    assert!(styles.len() > 30 && styles.iter().all(|s| *s == "neutral"));
    let warning = warning.expect("a warning");
    assert!(
        warning.contains("--emotion NAME or --control-port PORT"),
        "{warning}"
    );
}

#[test]
fn a_skeleton_without_a_head_joint_still_sends_a_head() {
    if require_python_osc().is_none() {
        return;
    }
    let (osceleton, vrchat) = (Listener::start(0), Listener::start(0));
    let source = fixture("bandai-namco/dataset-1_bow_normal_001.bvh");
    let stderr = stream(&[
        "--source",
        source.to_str().unwrap(),
        "--speed",
        "0",
        "--control-port",
        "0",
        "--osc",
        &format!("127.0.0.1:{},osceleton", osceleton.port),
        "--osc",
        &format!(
            "127.0.0.1:{},vrchat,vrchat.trackers=[\"hip\",\"head\"]",
            vrchat.port
        ),
    ]);
    let quiet = Duration::from_millis(1500);
    let o = osceleton.collect(quiet, Duration::from_secs(30));
    let v = vrchat.collect(quiet, Duration::from_secs(30));
    let joints = |name: &str| {
        o.iter()
            .filter(|m| m.addr == "/joint" && m.s(0) == name)
            .collect::<Vec<_>>()
    };
    let (heads, necks) = (joints("head"), joints("neck"));
    let vr_heads = v
        .iter()
        .filter(|m| m.addr == "/tracking/trackers/head/position")
        .count();
    let hips = v
        .iter()
        .filter(|m| m.addr == "/tracking/trackers/1/position")
        .count();
    let warnings = stderr.matches("has no head-top joint").count();
    // The derived head: 13 cm above the neck for an upright performer (frame 0).
    let rise = (heads[0].f(3) - necks[0].f(3)) * 1920.0 / 1000.0;
    eprintln!(
        "Bandai bow: OSCeleton head in {} of {} frames ({:.0} mm above the neck at frame 0), VRChat head tracker in {vr_heads} of {hips} frames, {warnings} warning",
        heads.len(),
        necks.len(),
        -rise * 1000.0
    );
    assert_eq!(heads.len(), necks.len());
    assert_eq!(heads.len(), 138);
    assert_eq!(vr_heads, hips);
    assert_eq!(warnings, 1, "{stderr}");
    assert!((-rise - 0.13).abs() < 0.02, "{rise}");
}
