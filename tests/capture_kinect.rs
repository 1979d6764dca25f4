//! The Kinect source end to end through the real FFI path: OpenNI2 (linked, opening its
//! "Dummy" device by URI), NiTE2 loaded at run time — here the C test double of
//! `tests/nite_double/`, playing a scene made from a real Kinect v2 recording — and the
//! frame loop, struct decoding and user lifecycle of `capture::kinect`.
#![cfg(feature = "kinect")]

mod nite_double;

use moodcast::capture::kinect::{KinectOptions, KinectSource, UserEvent};
use moodcast::capture::nite::{NiteLibrary, UserTracker};
use moodcast::capture::{CaptureConfig, Source};
use moodcast::skeleton::{Frame, TrackingState};
use nite_double::Redist;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn config(redist: &Redist, device_uri: &str) -> CaptureConfig {
    CaptureConfig {
        nite2_path: redist.path().display().to_string(),
        device_uri: device_uri.into(),
        ..CaptureConfig::default()
    }
}

fn quick() -> KinectOptions {
    KinectOptions {
        stall_timeout: Duration::from_millis(300),
        backoff_initial: Duration::from_millis(40),
        backoff_max: Duration::from_millis(160),
        ..KinectOptions::default()
    }
}

/// Reads frames until `done` says so (or `limit` passes); returns frames and events.
fn run(
    source: &mut KinectSource,
    limit: Duration,
    mut done: impl FnMut(&[Frame], &[UserEvent]) -> bool,
) -> (Vec<Frame>, Vec<UserEvent>) {
    let stop = AtomicBool::new(false);
    let start = Instant::now();
    let mut frames = Vec::new();
    let mut events = Vec::new();
    while start.elapsed() < limit {
        let frame = source
            .next_frame(&stop)
            .expect("a live source never fails")
            .expect("a live source never ends");
        frames.push(frame);
        events.extend(source.drain_events());
        if done(&frames, &events) {
            break;
        }
    }
    (frames, events)
}

fn events_of(events: &[UserEvent], user: u32) -> Vec<UserEvent> {
    events
        .iter()
        .filter(|e| match e {
            UserEvent::New(u)
            | UserEvent::Calibrating(u)
            | UserEvent::Tracked(u)
            | UserEvent::TrackingLost(u)
            | UserEvent::Lost(u) => *u == user,
            UserEvent::CalibrationFailed { user: u, .. } => *u == user,
            _ => false,
        })
        .cloned()
        .collect()
}

#[test]
fn users_appear_calibrate_are_tracked_and_leave_with_the_played_joint_values() {
    let redist = Redist::new(
        "rate_hz 100\ncalibration_frames 2\ncalibration_error_frames 1\nexpect_uri Dummy",
    );
    let hooks = redist.hooks();
    // Where cargo runs the tests (the package root). Not read from `current_dir` here: a
    // test beside this one may be inside NiTE2's data folder at this very moment.
    let cwd = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .canonicalize()
        .unwrap();
    let mut source = KinectSource::open_with(&config(&redist, "Dummy"), quick())
        .expect("open through the double");
    // Other tests of this process open trackers (and change directory for a moment) in
    // parallel, one of them 600 in a row: the working directory must come back to where
    // it was, at the latest when they are done (20 s is far beyond their few seconds).
    let deadline = Instant::now() + Duration::from_secs(20);
    let restored = loop {
        if std::env::current_dir().and_then(|d| d.canonicalize()).ok() == Some(cwd.clone()) {
            break true;
        }
        if Instant::now() > deadline {
            break false;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(
        restored,
        "the working directory is restored to {}: it is {:?}",
        cwd.display(),
        std::env::current_dir()
    );
    assert!(source.describe().contains("Dummy"), "{}", source.describe());
    assert_eq!(source.skeleton().len(), 15);
    let scene = nite_double::scene();
    let (frames, events) = run(&mut source, Duration::from_secs(20), |frames, events| {
        events.contains(&UserEvent::Lost(1))
            && events.contains(&UserEvent::Lost(2))
            && frames.len() > 3
    });

    // Lifecycle: every user goes through NiTE's states in order.
    for user in [1, 2] {
        assert_eq!(
            events_of(&events, user),
            vec![
                UserEvent::New(user),
                UserEvent::Calibrating(user),
                UserEvent::CalibrationFailed {
                    user,
                    reason: "hands"
                },
                UserEvent::Tracked(user),
                UserEvent::TrackingLost(user),
                UserEvent::Lost(user),
            ],
            "events: {events:?}"
        );
    }
    let stats = source.stats();
    assert_eq!(
        (
            stats.users_new,
            stats.skeletons_tracked,
            stats.users_lost,
            stats.calibration_errors
        ),
        (2, 2, 2, 2)
    );
    assert_eq!((stats.read_errors, stats.device_losses), (0, 0));
    assert_eq!(
        hooks.skeletons_started(),
        2,
        "tracking is started for every new user"
    );
    assert_eq!(
        hooks.by_device_calls(),
        1,
        "a device URI goes through niteInitializeUserTrackerByDevice"
    );
    assert_eq!(hooks.smoothing(), 0.0);

    // Which scene frame each moodcast frame is: the first frame with user 1 tracked is
    // found by its joints; from there seq counts scene frames.
    let (first, k) = frames
        .iter()
        .find_map(|f| {
            let b = f.body(1)?;
            let x = b.joints[0].position.x;
            let k = scene.iter().position(|s| {
                s.users
                    .iter()
                    .any(|u| u.id == 1 && (u.joints[0][0] as f64 * 1e-3 - x).abs() < 1e-9)
            })?;
            Some((f, k))
        })
        .expect("user 1 is tracked at some point");
    let k0 = k as i64 - first.seq as i64;
    let mut bodies_seen = 0;
    let mut last_time = -1;
    for f in &frames {
        assert!(f.time_us > last_time, "time runs forward");
        last_time = f.time_us;
        let k = usize::try_from(k0 + f.seq as i64).expect("scene index");
        let base = scene[k0 as usize].timestamp_us as i64;
        assert_eq!(
            f.time_us,
            scene[k].timestamp_us as i64 - base,
            "time from the device clock"
        );
        for body in &f.bodies {
            let played = scene[k]
                .users
                .iter()
                .find(|u| u.id == body.id)
                .expect("only played users");
            for (j, (got, want)) in body.joints.iter().zip(&played.joints).enumerate() {
                let p = glam::DVec3::new(want[0] as f64, want[1] as f64, want[2] as f64) * 1e-3;
                assert!(
                    (got.position - p).length() < 1e-9,
                    "frame {k} user {} joint {j}: {:?} vs {p:?}",
                    body.id,
                    got.position
                );
                assert_eq!(got.confidence, want[3]);
                let state = match want[3] {
                    c if c > 0.5 => TrackingState::Tracked,
                    c if c > 0.0 => TrackingState::Inferred,
                    _ => TrackingState::NotTracked,
                };
                assert_eq!(got.state, state);
                if want[8] > 0.0 {
                    let q = got
                        .orientation
                        .expect("an oriented joint keeps its orientation");
                    let w = glam::DQuat::from_xyzw(
                        want[4] as f64,
                        want[5] as f64,
                        want[6] as f64,
                        want[7] as f64,
                    )
                    .normalize();
                    assert!(q.dot(w).abs() > 1.0 - 1e-6, "{q:?} vs {w:?}");
                } else {
                    assert_eq!(got.orientation, None);
                }
            }
            bodies_seen += 1;
        }
    }
    assert!(bodies_seen > 60, "only {bodies_seen} bodies arrived");
    assert!(
        frames.iter().any(|f| f.bodies.len() == 2),
        "both users at once"
    );
    assert!(frames.iter().any(|f| {
        scene[(k0 + f.seq as i64) as usize]
            .users
            .iter()
            .any(|u| u.id == 1)
            && f.body(1).is_some()
    }));
    // The played confidences include inferred joints (0.5) and they arrive as such.
    assert!(
        frames
            .iter()
            .flat_map(|f| &f.bodies)
            .flat_map(|b| &b.joints)
            .any(|j| j.state == TrackingState::Inferred)
    );

    drop(source);
    assert_eq!(hooks.frames_alive(), 0, "every frame read was released");
    assert_eq!(hooks.trackers_alive(), 0, "the tracker was shut down");
    assert_eq!(
        hooks.sessions(),
        0,
        "niteInitialize is balanced by niteShutdown"
    );
}

#[test]
fn a_few_failed_reads_are_counted_and_survived() {
    let redist = Redist::new("rate_hz 100\ncalibration_frames 1\nread_errors_at 20 2");
    let mut source = KinectSource::open_with(&config(&redist, "Dummy"), quick()).unwrap();
    let (frames, _) = run(&mut source, Duration::from_secs(10), |frames, _| {
        frames.last().is_some_and(|f| f.seq >= 40)
    });
    let stats = source.stats();
    assert!((1..=2).contains(&stats.read_errors), "{stats:?}");
    assert_eq!(stats.device_losses, 0, "{stats:?}");
    assert!(
        frames
            .windows(2)
            .all(|w| w[1].seq > w[0].seq && w[1].time_us > w[0].time_us)
    );
}

#[test]
fn a_device_lost_mid_stream_is_reported_and_reopened_with_backoff() {
    let redist = Redist::new(
        "rate_hz 100\ncalibration_frames 1\nlose_device_at 30\ninit_failures_after_loss 2",
    );
    let hooks = redist.hooks();
    let mut source = KinectSource::open_with(&config(&redist, "Dummy"), quick()).unwrap();
    let lost_at = std::cell::Cell::new(None);
    let (frames, events) = run(&mut source, Duration::from_secs(15), |frames, events| {
        if lost_at.get().is_none()
            && events
                .iter()
                .any(|e| matches!(e, UserEvent::DeviceLost { .. }))
        {
            lost_at.set(Some(frames.len()));
        }
        lost_at.get().is_some_and(|n| frames.len() > n + 20)
    });
    let reason = events
        .iter()
        .find_map(|e| match e {
            UserEvent::DeviceLost { reason } => Some(reason.clone()),
            _ => None,
        })
        .expect("the loss is reported");
    assert!(reason.contains("no frame from NiTE2"), "{reason}");
    assert!(
        events.contains(&UserEvent::Reconnected { attempts: 3 }),
        "{events:?}"
    );
    let stats = source.stats();
    assert_eq!(
        (stats.device_losses, stats.reopen_failures, stats.reconnects),
        (1, 2, 1),
        "{stats:?}"
    );
    // Users are released at the loss and come back as new users after it.
    assert_eq!(
        events.iter().filter(|e| **e == UserEvent::New(1)).count(),
        2,
        "{events:?}"
    );
    assert!(events.contains(&UserEvent::Lost(1)));
    // Time and seq keep running forward across the restart of the device clock.
    assert!(
        frames
            .windows(2)
            .all(|w| w[1].seq > w[0].seq && w[1].time_us > w[0].time_us)
    );
    let gap = frames
        .windows(2)
        .map(|w| w[1].time_us - w[0].time_us)
        .max()
        .unwrap();
    assert!(
        gap >= 300_000,
        "the outage shows as a gap in time ({gap} µs)"
    );
    assert!(frames.last().unwrap().body(1).is_some(), "tracking resumed");
    assert_eq!(hooks.trackers_alive(), 1);
    assert_eq!(hooks.trackers_created(), 2);
    drop(source);
    assert_eq!(
        (
            hooks.trackers_alive(),
            hooks.frames_alive(),
            hooks.sessions()
        ),
        (0, 0, 0)
    );
}

#[test]
fn reads_that_keep_failing_become_a_device_loss_and_recover() {
    let redist = Redist::new("rate_hz 100\ncalibration_frames 1\nread_errors_at 10 8");
    let mut source = KinectSource::open_with(&config(&redist, "Dummy"), quick()).unwrap();
    let (frames, events) = run(&mut source, Duration::from_secs(15), |_, events| {
        events
            .iter()
            .any(|e| matches!(e, UserEvent::Reconnected { .. }))
            && events
                .iter()
                .filter(|e| **e == UserEvent::Tracked(1))
                .count()
                >= 2
    });
    let stats = source.stats();
    assert!(
        stats.device_losses >= 1 && stats.read_errors >= 3,
        "{stats:?}"
    );
    assert!(events.iter().any(|e| matches!(e, UserEvent::DeviceLost { reason } if reason.contains("failed reads in a row"))), "{events:?}");
    assert!(frames.last().unwrap().body(1).is_some());
}

#[test]
fn stop_ends_the_source_promptly_while_streaming_and_while_reconnecting() {
    for conf in [
        "rate_hz 30",
        "rate_hz 100\nlose_device_at 5\ninit_failures_after_loss 100000",
    ] {
        let redist = Redist::new(conf);
        let mut source = KinectSource::open_with(&config(&redist, "Dummy"), quick()).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let reader = std::thread::spawn(move || {
            let mut n = 0;
            while source.next_frame(&flag).unwrap().is_some() {
                n += 1;
            }
            (n, source)
        });
        std::thread::sleep(Duration::from_millis(700));
        let asked = Instant::now();
        stop.store(true, Ordering::Relaxed);
        let (n, source) = reader.join().unwrap();
        let took = asked.elapsed();
        assert!(
            took < Duration::from_millis(150),
            "{conf}: stop took {took:?}"
        );
        assert!(n > 0, "{conf}: no frame before stop");
        drop(source);
    }
}

#[test]
fn a_missing_data_folder_names_where_it_looked() {
    let redist = Redist::with_data("", false);
    let e = KinectSource::open(&config(&redist, "Dummy"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("NiTE2/s.dat") && e.contains(&redist.path().display().to_string()),
        "{e}"
    );
}

#[test]
fn a_missing_device_is_a_clear_error() {
    let redist = Redist::new("");
    let e = KinectSource::open(&config(&redist, "freenect://7"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("freenect://7") && e.contains("ONI_STATUS"),
        "{e}"
    );
}

#[test]
fn the_default_device_path_uses_nite_initialize_user_tracker() {
    let redist = Redist::new("rate_hz 100\ncalibration_frames 0");
    let hooks = redist.hooks();
    let lib = NiteLibrary::load(&redist.library().display().to_string()).unwrap();
    assert_eq!(lib.version().to_string(), "2.2.0.11");
    let session = lib.initialize().unwrap();
    let mut tracker = UserTracker::create(&session, None, 0.25).unwrap();
    assert_eq!(hooks.smoothing(), 0.25);
    assert_eq!(hooks.by_device_calls(), 0);
    let mut new_users = 0;
    let mut tracked = 0;
    let start = Instant::now();
    while tracked < 5 && start.elapsed() < Duration::from_secs(5) {
        if !tracker.wait_ready(Duration::from_millis(100)) {
            continue;
        }
        let frame = tracker.read_frame().unwrap();
        for u in frame.users() {
            if u.state & moodcast::capture::nite_abi::NITE_USER_STATE_NEW != 0 {
                new_users += 1;
                frame.tracker().start_skeleton_tracking(u.id).unwrap();
            }
            if u.skeleton.state == moodcast::capture::nite_abi::NITE_SKELETON_TRACKED {
                tracked += 1;
            }
        }
    }
    assert_eq!(new_users, 1);
    assert!(tracked >= 5);
    assert_eq!(
        hooks.frames_alive(),
        1,
        "only the double's own newest frame is alive"
    );
    drop(tracker);
    drop(session);
    assert_eq!((hooks.frames_alive(), hooks.sessions()), (0, 0));
}

#[test]
fn trackers_started_at_once_from_two_installs_each_find_their_own_data_folder() {
    // NiTE2 reads NiTE2/ in the working directory, which all threads share: two threads
    // creating trackers at once must each run in their own install's folder.
    let installs = [
        Redist::new("rate_hz 100\ncalibration_frames 0"),
        Redist::new("rate_hz 100\ncalibration_frames 0"),
    ];
    std::thread::scope(|scope| {
        for redist in &installs {
            scope.spawn(move || {
                let lib = NiteLibrary::load(&redist.library().display().to_string()).unwrap();
                let session = lib.initialize().unwrap();
                for i in 0..300 {
                    let tracker = UserTracker::create(&session, None, 0.0);
                    assert!(tracker.is_ok(), "creation {i}: {:?}", tracker.err());
                }
            });
        }
    });
}
