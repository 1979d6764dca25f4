//! `moodcast devices` and `moodcast stream --source kinect` as a user meets them: without
//! the `kinect` feature, without NiTE2, with the NiTE2 double and OpenNI2's Dummy device,
//! and end to end from the double through the pipeline out over OSC (OSCeleton schema)
//! into a second moodcast recording that OSC input.

#[cfg(feature = "kinect")]
mod nite_double;

use std::process::{Command, Output};

fn moodcast() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_moodcast"));
    // Only what a test sets decides where NiTE2 is.
    c.env_remove("NITE2_REDIST64").env_remove("NITE2_REDIST");
    c
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[cfg(not(feature = "kinect"))]
#[test]
fn without_the_feature_devices_and_stream_say_how_to_get_it() {
    for args in [
        vec!["devices"],
        vec!["stream", "--source", "kinect", "--no-status"],
    ] {
        let out = moodcast().args(&args).output().unwrap();
        let (_, err) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        for needle in [
            "--features kinect",
            "libopenni2-dev libclang-dev",
            "NiTE2",
            "osc:7110",
        ] {
            assert!(
                err.contains(needle),
                "{args:?}: {needle:?} missing from: {err}"
            );
        }
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[cfg(feature = "kinect")]
mod with_the_feature {
    use super::*;
    use moodcast::formats::{ReadOptions, read_clip};
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    use std::time::{Duration, Instant};

    fn config_file(
        dir: &std::path::Path,
        nite2_path: &std::path::Path,
        uri: &str,
    ) -> std::path::PathBuf {
        let path = dir.join("moodcast.toml");
        std::fs::write(
            &path,
            format!(
                "[capture]\nnite2_path = {:?}\ndevice_uri = {uri:?}\n",
                nite2_path.display().to_string()
            ),
        )
        .unwrap();
        path
    }

    #[test]
    fn devices_without_nite2_says_what_is_missing_and_fails() {
        let empty = tempfile::tempdir().unwrap();
        let out = moodcast()
            .args(["devices", "--nite2"])
            .arg(empty.path())
            .output()
            .unwrap();
        let (stdout, err) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{stdout}{err}");
        assert!(stdout.contains("OpenNI2 2.2"), "{stdout}");
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            assert!(stdout.contains("devices: none"), "{stdout}");
        }
        for needle in [
            "NiTE2 not found",
            &empty.path().join("libNiTE2.so").display().to_string(),
            "NITE2_REDIST64",
            "install.sh",
            "libfreenect2",
            "Orbbec",
            "--open Dummy",
        ] {
            assert!(stdout.contains(needle), "{needle:?} missing from: {stdout}");
        }
        assert!(
            err.contains("problem(s)") && !err.contains("panicked"),
            "{err}"
        );
    }

    #[test]
    fn devices_with_nite2_and_the_dummy_device_is_ready() {
        let redist = nite_double::Redist::new("");
        let out = moodcast()
            .args(["devices", "--open", "Dummy", "--nite2"])
            .arg(redist.path())
            .output()
            .unwrap();
        let (stdout, err) = text(&out);
        assert!(out.status.success(), "{stdout}{err}");
        for needle in [
            "opened Dummy: vendor \"Table Tennis\"",
            "depth: 320x240 @ 30 Hz depth 1 mm",
            "color: 320x240 @ 30 Hz RGB888",
            "NiTE2 2.2.0.11 loaded from",
            "NiTE2 data:",
            "ready",
        ] {
            assert!(stdout.contains(needle), "{needle:?} missing from: {stdout}");
        }
    }

    #[test]
    fn stream_from_kinect_without_nite2_says_what_is_missing() {
        let dir = tempfile::tempdir().unwrap();
        let config = config_file(dir.path(), dir.path(), "");
        let out = moodcast()
            .args([
                "--config",
                config.to_str().unwrap(),
                "stream",
                "--source",
                "kinect",
                "--no-status",
            ])
            .output()
            .unwrap();
        let (_, err) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains("NiTE2 not found")
                && err.contains("NITE2_REDIST64")
                && !err.contains("panicked"),
            "{err}"
        );
    }

    #[test]
    fn stream_from_kinect_with_no_device_says_what_to_install() {
        let redist = nite_double::Redist::new("");
        let dir = tempfile::tempdir().unwrap();
        let config = config_file(dir.path(), redist.path(), "");
        let out = moodcast()
            .args([
                "--config",
                config.to_str().unwrap(),
                "stream",
                "--source",
                "kinect",
                "--no-status",
            ])
            .output()
            .unwrap();
        let (_, err) = text(&out);
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            assert_eq!(out.status.code(), Some(1), "{err}");
            assert!(
                err.contains("OpenNI2 sees no device") && err.contains("libfreenect"),
                "{err}"
            );
        }
        assert!(!err.contains("panicked"), "{err}");
    }

    /// NiTE2 double -> kinect source -> pipeline -> OSCeleton over UDP -> a second moodcast
    /// recording `osc:PORT`: the joints that come out are the ones the double played.
    #[test]
    fn kinect_frames_go_through_the_pipeline_and_out_over_osc() {
        let redist = nite_double::Redist::new("rate_hz 60\ncalibration_frames 1\nloop 1");
        let dir = tempfile::tempdir().unwrap();
        let config = config_file(dir.path(), redist.path(), "Dummy");
        let port = std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let recording = dir.path().join("received.mcr");
        let mut receiver = moodcast()
            .args([
                "record",
                "--no-status",
                "--duration",
                "4",
                "--source",
                &format!("osc:{port}"),
                "--out",
            ])
            .arg(&recording)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(receiver.stderr.take().unwrap()).lines();
        let start = Instant::now();
        loop {
            let line = lines.next().expect("receiver started").unwrap();
            if line.contains("recording osc:") {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(30));
        }
        let sender = moodcast()
            .args([
                "--config",
                config.to_str().unwrap(),
                "stream",
                "--source",
                "kinect",
                "--no-status",
                "--osc",
            ])
            .arg(format!("127.0.0.1:{port},osceleton"))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let status = receiver.wait().unwrap();
        // The stream runs until interrupted: SIGINT, as Ctrl-C would.
        Command::new("kill")
            .args(["-INT", &sender.id().to_string()])
            .status()
            .unwrap();
        let out = sender.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "stream: {err}");
        assert!(status.success());
        let (clip, _) = read_clip(&recording, &ReadOptions::default()).unwrap();
        let with_user: Vec<_> = clip.frames.iter().filter(|f| f.body(1).is_some()).collect();
        assert!(
            with_user.len() > 30,
            "{} frames with user 1 arrived",
            with_user.len()
        );
        // OSCeleton's normalised coordinates carry f32 precision: within 1 mm.
        let scene = nite_double::scene();
        let head = clip
            .skeleton
            .kinect_index(moodcast::skeleton::KinectJoint::Head)
            .unwrap();
        for f in with_user {
            let got = f.body(1).unwrap().joints[head].position;
            let best = scene
                .iter()
                .flat_map(|s| s.users.iter().filter(|u| u.id == 1))
                .map(|u| {
                    let p = glam::DVec3::new(
                        u.joints[0][0] as f64,
                        u.joints[0][1] as f64,
                        u.joints[0][2] as f64,
                    ) * 1e-3;
                    (p - got).length()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-3,
                "head {got:?} is {best} m from every played head"
            );
        }
    }
}
