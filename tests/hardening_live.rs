//! Issue 15's live cases as whole streams: `moodcast stream --source osc:PORT` with real
//! UDP sockets on 127.0.0.1, a sender of a real body (OSCeleton `/joint` messages, one
//! bundle per frame at 30 fps) and what the native schema delivers to a receiver:
//! - a sender that goes silent gets its body released on the clock (`/moodcast/body/lost`);
//! - stray datagrams neither split frames nor make the real body flicker;
//! - a flood from another program does not starve the real body;
//! - int64 "coordinates" do not move a joint.
//!
//! Figures are printed (`--nocapture`).

mod cli_support;
mod osc_sender;
use cli_support::{free_port, moodcast};
use osc_sender::{OSCELETON_JOINTS, osceleton_bundle};

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use std::net::UdpSocket;
use std::process::{Child, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Raw millimetres of a standing figure, with a sway of `t` seconds.
fn joint_mm(k: usize, t: f64) -> [f32; 3] {
    let (x, y) = match k {
        0 => (0.0, 700.0),
        1 => (0.0, 500.0),
        2 => (0.0, 250.0),
        3 => (-180.0, 480.0),
        4 => (-300.0, 250.0),
        5 => (-350.0, 0.0),
        6 => (180.0, 480.0),
        7 => (300.0, 250.0),
        8 => (350.0, 0.0),
        9 => (-100.0, 0.0),
        10 => (-110.0, -450.0),
        11 => (-120.0, -880.0),
        12 => (100.0, 0.0),
        13 => (110.0, -450.0),
        _ => (120.0, -880.0),
    };
    let sway = 50.0 * (t * 2.0).sin();
    [(x + sway) as f32, y as f32, 2500.0]
}

/// One frame of user `user` as one OSCeleton bundle.
fn body_bundle(user: i32, t: f64) -> Vec<u8> {
    osceleton_bundle(user, |k| joint_mm(k, t))
}

fn message(addr: &str, args: Vec<OscType>) -> Vec<u8> {
    rosc::encoder::encode(&OscPacket::Message(OscMessage {
        addr: addr.into(),
        args,
    }))
    .unwrap()
}

/// A running `moodcast stream --source osc:PORT` sending the native schema to `receiver`.
struct Stream {
    child: Child,
    input: u16,
    receiver: UdpSocket,
    stats: tempfile::NamedTempFile,
}

fn start(emotion: &str) -> Stream {
    let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
    receiver
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let input = free_port();
    let stats = tempfile::NamedTempFile::new().unwrap();
    let child = moodcast()
        .args([
            "stream",
            "--source",
            &format!("osc:{input}"),
            "--emotion",
            emotion,
            "--no-status",
            "--control-port",
            "0",
            "--osc",
            &format!(
                "127.0.0.1:{},moodcast",
                receiver.local_addr().unwrap().port()
            ),
            "--force",
            "--stats-json",
        ])
        .arg(stats.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The source is bound when it answers: wait until a probe frame comes out.
    let s = Stream {
        child,
        input,
        receiver,
        stats,
    };
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let t = Instant::now();
    let mut buf = [0u8; 65536];
    loop {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "the stream never answered"
        );
        sender
            .send_to(&body_bundle(1, 0.0), ("127.0.0.1", input))
            .unwrap();
        if s.receiver.recv(&mut buf).is_ok() {
            break;
        }
    }
    s
}

/// What the receiver saw.
#[derive(Debug, Default)]
struct Seen {
    frames: u64,
    /// Frames holding body 1.
    with_body1: u64,
    new: Vec<(Instant, i32)>,
    lost: Vec<(Instant, i32)>,
    /// Largest |coordinate| of body 1's joints, metres.
    max_abs: f32,
}

fn receive(sock: &UdpSocket, until: Instant, seen: &mut Seen) {
    let mut buf = [0u8; 65536];
    while Instant::now() < until {
        let Ok(n) = sock.recv(&mut buf) else { continue };
        let now = Instant::now();
        let Ok((_, packet)) = rosc::decoder::decode_udp(&buf[..n]) else {
            continue;
        };
        let mut pending = vec![packet];
        while let Some(p) = pending.pop() {
            match p {
                OscPacket::Bundle(b) => pending.extend(b.content),
                OscPacket::Message(m) => match (m.addr.as_str(), m.args.as_slice()) {
                    ("/moodcast/frame", _) => seen.frames += 1,
                    ("/moodcast/body", [OscType::Int(1), ..]) => seen.with_body1 += 1,
                    ("/moodcast/body/new", [OscType::Int(id)]) => seen.new.push((now, *id)),
                    ("/moodcast/body/lost", [OscType::Int(id)]) => seen.lost.push((now, *id)),
                    (
                        "/moodcast/joint",
                        [
                            OscType::Int(1),
                            _,
                            OscType::Float(x),
                            OscType::Float(y),
                            OscType::Float(z),
                            ..,
                        ],
                    ) => {
                        seen.max_abs = seen.max_abs.max(x.abs()).max(y.abs()).max(z.abs());
                    }
                    _ => {}
                },
            }
        }
    }
}

/// Sends the real body at 30 fps for `seconds` from a thread.
fn real_sender(input: u16, seconds: f64) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let start = Instant::now();
        let mut n = 0u64;
        while start.elapsed().as_secs_f64() < seconds {
            let due = start + Duration::from_secs_f64(n as f64 / 30.0);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            sock.send_to(&body_bundle(1, n as f64 / 30.0), ("127.0.0.1", input))
                .unwrap();
            n += 1;
        }
        n
    })
}

/// Stops the stream with SIGINT and returns its stats JSON and stderr.
fn stop(s: Stream) -> (serde_json::Value, String) {
    stop_with(s, libc::SIGINT)
}

/// Stops the stream with `signal` and returns its stats JSON and stderr.
fn stop_with(s: Stream, signal: i32) -> (serde_json::Value, String) {
    unsafe { libc::kill(s.child.id() as i32, signal) };
    let out = s.child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let json = std::fs::read_to_string(s.stats.path()).unwrap();
    (serde_json::from_str(&json).unwrap(), stderr)
}

#[test]
fn a_silent_sender_releases_its_body_on_the_clock() {
    // Item 12: after the sender stops, the body is announced lost within the body
    // timeout (1 s) plus the window's delay, not when input resumes.
    for emotion in ["neutral", "angry"] {
        let s = start(emotion);
        let sent = real_sender(s.input, 2.0);
        let mut seen = Seen::default();
        receive(
            &s.receiver,
            Instant::now() + Duration::from_millis(2000),
            &mut seen,
        );
        let sent = sent.join().unwrap();
        let stopped = Instant::now();
        receive(&s.receiver, stopped + Duration::from_secs(5), &mut seen);
        let lost: Vec<_> = seen.lost.iter().filter(|(_, id)| *id == 1).collect();
        let (stats, stderr) = stop(s);
        assert_eq!(lost.len(), 1, "{emotion}: {seen:?}\n{stderr}");
        let after = lost[0].0.saturating_duration_since(stopped);
        println!(
            "{emotion}: {sent} frames sent, body 1 lost {:.0} ms after the sender stopped; idle frames {}",
            after.as_secs_f64() * 1e3,
            stats["source_counters"]["idle_frames"]
        );
        assert!(after < Duration::from_secs(3), "{emotion}: {after:?}");
    }
}

#[test]
fn stray_datagrams_neither_split_frames_nor_make_the_body_flicker() {
    // Item 14: while the real body comes at 30 fps, another program sends one joint of
    // body 1, one joint of body 77 and junk, 300 datagrams a second.
    let s = start("neutral");
    let input = s.input;
    let stop_strays = Arc::new(AtomicBool::new(false));
    let strays = {
        let stop = stop_strays.clone();
        std::thread::spawn(move || {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut n = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let d = match n % 3 {
                    0 => message(
                        "/joint",
                        vec![
                            OscType::String("head".into()),
                            OscType::Int(1),
                            OscType::Float(0.0),
                            OscType::Float(0.0),
                            OscType::Float(2000.0),
                        ],
                    ),
                    1 => message(
                        "/joint",
                        vec![
                            OscType::String("l_hand".into()),
                            OscType::Int(77),
                            OscType::Float(5.0),
                            OscType::Float(5.0),
                            OscType::Float(2000.0),
                        ],
                    ),
                    _ => b"stray junk".to_vec(),
                };
                let _ = sock.send_to(&d, ("127.0.0.1", input));
                n += 1;
                std::thread::sleep(Duration::from_micros(3333));
            }
            n
        })
    };
    let sender = real_sender(input, 4.0);
    let mut seen = Seen::default();
    let t = Instant::now();
    receive(&s.receiver, t + Duration::from_secs(4), &mut seen);
    let secs = t.elapsed().as_secs_f64();
    let sent = sender.join().unwrap();
    stop_strays.store(true, Ordering::Relaxed);
    let strays = strays.join().unwrap();
    let (stats, _) = stop(s);
    let fps = seen.frames as f64 / secs;
    println!(
        "strays: {strays} stray datagrams, {sent} real frames sent; out: {} frames ({fps:.1}/s), {} with body 1, body-new events {:?}, lost {:?}; fragments {}",
        seen.frames,
        seen.with_body1,
        seen.new.iter().map(|(_, id)| id).collect::<Vec<_>>(),
        seen.lost.iter().map(|(_, id)| id).collect::<Vec<_>>(),
        stats["source_counters"]["fragments"]
    );
    assert!(fps <= 62.0, "{fps} frames/s");
    assert!(
        seen.lost.iter().all(|(_, id)| *id != 1),
        "body 1 flickered: {seen:?}"
    );
    assert!(
        seen.new.iter().all(|(_, id)| *id != 77),
        "a fragment became a body"
    );
    assert!(seen.with_body1 as f64 >= 0.9 * 30.0 * secs, "{seen:?}");
}

/// The flood's rate, datagrams a second.
const FLOOD_PER_S: u64 = 130_000;

#[test]
fn a_flood_does_not_starve_the_real_body() {
    // Item 15: another program sends as fast as it can (made-up users, junk, ignored
    // addresses) while the real body comes at 30 fps.
    let s = start("neutral");
    let input = s.input;
    let stop_flood = Arc::new(AtomicBool::new(false));
    let flooded = Arc::new(AtomicU64::new(0));
    let flood = {
        let (stop, count) = (stop_flood.clone(), flooded.clone());
        std::thread::spawn(move || {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut n = 0u64;
            let started = Instant::now();
            let junk = [
                message(
                    "/joint",
                    vec![
                        OscType::String("head".into()),
                        OscType::Int(1000),
                        OscType::Float(0.1),
                        OscType::Float(0.2),
                        OscType::Float(1.0),
                    ],
                ),
                message("/elsewhere", vec![OscType::Int(1)]),
                b"#bundle\0junkjunk".to_vec(),
            ];
            while !stop.load(Ordering::Relaxed) {
                let mut d = junk[(n % 3) as usize].clone();
                if n.is_multiple_of(3) {
                    // A different made-up user each time.
                    let user = 1000 + (n / 3 % 5000) as i32;
                    d = message(
                        "/joint",
                        vec![
                            OscType::String(OSCELETON_JOINTS[(n % 15) as usize].into()),
                            OscType::Int(user),
                            OscType::Float(0.1),
                            OscType::Float(0.2),
                            OscType::Float(1.0),
                        ],
                    );
                }
                let _ = sock.send_to(&d, ("127.0.0.1", input));
                n += 1;
                // At most FLOOD_PER_S (the 1.3 M in 10 s), in 10 ms batches.
                if n.is_multiple_of(FLOOD_PER_S / 100)
                    && let Some(wait) = (started
                        + Duration::from_secs_f64(n as f64 / FLOOD_PER_S as f64))
                    .checked_duration_since(Instant::now())
                {
                    std::thread::sleep(wait);
                }
            }
            count.store(n, Ordering::Relaxed);
        })
    };
    let sender = real_sender(input, 5.0);
    let mut seen = Seen::default();
    let t = Instant::now();
    receive(&s.receiver, t + Duration::from_secs(5), &mut seen);
    let secs = t.elapsed().as_secs_f64();
    let sent = sender.join().unwrap();
    stop_flood.store(true, Ordering::Relaxed);
    flood.join().unwrap();
    let (stats, _) = stop(s);
    let n = flooded.load(Ordering::Relaxed);
    let per_s = seen.with_body1 as f64 / secs;
    println!(
        "flood: {n} datagrams in {secs:.1} s ({:.0}/s); real body: {sent} frames sent, {} delivered ({per_s:.1}/s); {} frames out; source: {}",
        n as f64 / secs,
        seen.with_body1,
        seen.frames,
        stats["source_counters"]
    );
    assert!(per_s >= 24.0, "the real body got {per_s:.1} frames/s");
    assert!(seen.frames as f64 / secs <= 62.0, "{} frames", seen.frames);
}

#[test]
fn int64_arguments_are_not_coordinates() {
    // Item 17: `/joint sihhh head 1 1 2 3` does not move body 1's head; it is counted as
    // malformed in the summary and --stats-json.
    let s = start("neutral");
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut seen = Seen::default();
    for k in 0..60 {
        sock.send_to(&body_bundle(1, k as f64 / 30.0), ("127.0.0.1", s.input))
            .unwrap();
        let bad = message(
            "/joint",
            vec![
                OscType::String("head".into()),
                OscType::Int(1),
                OscType::Long(1),
                OscType::Long(2),
                OscType::Long(3000),
            ],
        );
        sock.send_to(&bad, ("127.0.0.1", s.input)).unwrap();
        receive(
            &s.receiver,
            Instant::now() + Duration::from_millis(33),
            &mut seen,
        );
    }
    let (stats, stderr) = stop(s);
    println!(
        "int64: max |coordinate| of body 1 {:.2} m; source {}",
        seen.max_abs, stats["source_counters"]
    );
    assert!(seen.max_abs < 3.0, "{}", seen.max_abs);
    assert!(
        stats["source_counters"]["malformed"].as_u64().unwrap() >= 60,
        "{stats}"
    );
    assert!(stderr.contains("malformed"), "{stderr}");
}

/// Head messages of body 1 as (x, y, z, state), in arrival order.
fn head_track(sock: &UdpSocket, until: Instant, out: &mut Vec<[f32; 4]>) {
    let mut buf = [0u8; 65536];
    while Instant::now() < until {
        let Ok(n) = sock.recv(&mut buf) else { continue };
        let Ok((_, packet)) = rosc::decoder::decode_udp(&buf[..n]) else {
            continue;
        };
        let mut pending = vec![packet];
        while let Some(p) = pending.pop() {
            match p {
                OscPacket::Bundle(b) => pending.extend(b.content.into_iter().rev()),
                OscPacket::Message(m) => {
                    if let (
                        "/moodcast/joint",
                        [
                            OscType::Int(1),
                            OscType::String(name),
                            OscType::Float(x),
                            OscType::Float(y),
                            OscType::Float(z),
                            _,
                            OscType::Int(state),
                        ],
                    ) = (m.addr.as_str(), m.args.as_slice())
                        && name == "Head"
                    {
                        out.push([*x, *y, *z, *state as f32]);
                    }
                }
            }
        }
    }
}

#[test]
fn one_outlier_holds_the_joint_for_one_frame_not_the_window() {
    // Item 16: in a styled stream (a 2 s window), one frame whose head is at 3e38 mm
    // (a float's largest decade) and, later, one at 1e13 mm (1e10 m).
    let s = start("angry");
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut heads = Vec::new();
    let t0 = Instant::now();
    for k in 0..240u32 {
        let t = k as f64 / 30.0;
        let mut b = body_bundle(1, t);
        if k == 90 || k == 160 {
            let z = if k == 90 { 3e38f32 } else { 1e13 };
            let head = message(
                "/joint",
                vec![
                    OscType::String("head".into()),
                    OscType::Int(1),
                    OscType::Float(0.0),
                    OscType::Float(700.0),
                    OscType::Float(z),
                ],
            );
            b = rosc::encoder::encode(&OscPacket::Bundle(OscBundle {
                timetag: OscTime {
                    seconds: 0,
                    fractional: 1,
                },
                content: vec![rosc::decoder::decode_udp(&head).unwrap().1]
                    .into_iter()
                    .chain(match rosc::decoder::decode_udp(&b).unwrap().1 {
                        OscPacket::Bundle(x) => x.content.into_iter().skip(1).collect::<Vec<_>>(),
                        other => vec![other],
                    })
                    .collect(),
            }))
            .unwrap();
        }
        sock.send_to(&b, ("127.0.0.1", s.input)).unwrap();
        head_track(
            &s.receiver,
            t0 + Duration::from_secs_f64((k + 1) as f64 / 30.0),
            &mut heads,
        );
    }
    head_track(
        &s.receiver,
        Instant::now() + Duration::from_millis(300),
        &mut heads,
    );
    let _ = stop(s);
    let far = heads
        .iter()
        .filter(|h| h[..3].iter().any(|v| v.abs() > 10.0))
        .count();
    let blank = heads.iter().filter(|h| h[3] == 0.0).count();
    println!(
        "outliers: {} head messages, {far} beyond 10 m, {blank} not tracked (two outlier frames)",
        heads.len()
    );
    assert!(heads.len() > 150, "{}", heads.len());
    assert_eq!(far, 0);
    // Issue 22: one rule for a held outlier, from OSC as from a file: its last place,
    // inferred (state 1), never (0, 0, 0) not tracked.
    assert_eq!(blank, 0, "{blank} frames without the head");
}

#[test]
fn sigterm_and_sighup_stop_with_the_summary_and_stats() {
    for (name, signal) in [("SIGTERM", libc::SIGTERM), ("SIGHUP", libc::SIGHUP)] {
        let s = start("neutral");
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut seen = Seen::default();
        for k in 0..15 {
            sock.send_to(&body_bundle(1, k as f64 / 30.0), ("127.0.0.1", s.input))
                .unwrap();
            receive(
                &s.receiver,
                Instant::now() + Duration::from_millis(33),
                &mut seen,
            );
        }
        let (stats, stderr) = stop_with(s, signal);
        assert!(stderr.contains("frames captured"), "{name}: {stderr}");
        assert!(
            stats["telemetry"]["captured"].as_u64().unwrap() >= 10,
            "{name}: {stats}"
        );
        assert_eq!(stats["interrupted"], true, "{name}");
    }
}

/// Every `/moodcast/frame` and the joint messages of a whole `stream --speed 0` run
/// (received with an 8 MiB buffer, as far as `net.core.rmem_max` allows: the run sends
/// thousands of frames a second, and a busy machine's collector would lose some from the
/// default 208 KiB).
fn run_to_receiver(args: &[&str]) -> (std::process::Output, u64, Vec<rosc::OscMessage>) {
    let receiver = {
        let s = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::DGRAM, None).unwrap();
        let _ = s.set_recv_buffer_size(8 << 20);
        let addr: std::net::SocketAddr = ([127, 0, 0, 1], 0).into();
        s.bind(&addr.into()).unwrap();
        UdpSocket::from(s)
    };
    receiver
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let port = receiver.local_addr().unwrap().port();
    let child = moodcast()
        .args(args)
        .args([
            "--no-status",
            "--speed",
            "0",
            "--osc",
            &format!("127.0.0.1:{port},moodcast"),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let done = Arc::new(AtomicBool::new(false));
    let collector = {
        let done = done.clone();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 65536];
            let (mut frames, mut joints) = (0u64, Vec::new());
            let mut idle_since: Option<Instant> = None;
            loop {
                match receiver.recv(&mut buf) {
                    Ok(n) => {
                        idle_since = None;
                        let Ok((_, p)) = rosc::decoder::decode_udp(&buf[..n]) else {
                            continue;
                        };
                        let mut pending = vec![p];
                        while let Some(p) = pending.pop() {
                            match p {
                                OscPacket::Bundle(b) => pending.extend(b.content),
                                OscPacket::Message(m) if m.addr == "/moodcast/frame" => frames += 1,
                                OscPacket::Message(m) if m.addr == "/moodcast/joint" => {
                                    joints.push(m)
                                }
                                OscPacket::Message(_) => {}
                            }
                        }
                    }
                    Err(_) => {
                        if done.load(Ordering::Relaxed) {
                            let t = *idle_since.get_or_insert_with(Instant::now);
                            if t.elapsed() > Duration::from_millis(300) {
                                return (frames, joints);
                            }
                        }
                    }
                }
            }
        })
    };
    let out = child.wait_with_output().unwrap();
    done.store(true, Ordering::Relaxed);
    let (frames, joints) = collector.join().unwrap();
    (out, frames, joints)
}

#[test]
fn a_full_disk_under_stream_out_stops_writing_not_the_show() {
    // Item 5, on a 64 KiB tmpfs (needs root to mount; skipped with the reason otherwise,
    // and failed under CI=true).
    let Some(disk) = cli_support::SmallDisk::mount() else {
        return;
    };
    let mnt = disk.path.clone();
    let out_file = mnt.join("sent.mcr");
    let wave = cli_support::fixture("kinect-v2/Ges01_wavehand.csv");
    let (out, frames, _) = run_to_receiver(&[
        "stream",
        "--source",
        &wave,
        "--emotion",
        "angry",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let last = stderr.lines().last().unwrap_or("");
    println!("full disk: {frames} frames sent; last line: {last}");
    assert!(!out.status.success(), "{stderr}");
    assert!(frames >= 154, "the show went on: {frames} frames\n{stderr}");
    assert!(
        last.starts_with("moodcast: error: --out: writing stopped after "),
        "{last}"
    );
    assert!(last.contains(out_file.to_str().unwrap()), "{last}");
    assert_eq!(last.matches("No space left on device").count(), 1, "{last}");
    let written: u64 = last["moodcast: error: --out: writing stopped after ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(written > 5 && written < 154, "{written}");
    // The file keeps every frame written before the disk filled.
    let (clip, _) = moodcast::formats::read_clip(&out_file, &Default::default()).unwrap();
    println!(
        "full disk: {written} frames written, {} read back",
        clip.frames.len()
    );
    assert!(
        clip.frames.len() as u64 >= written,
        "{} < {written}",
        clip.frames.len()
    );
}

#[test]
fn stream_out_holds_what_was_sent() {
    // Item 8: a NaN joint marked tracked (confidence 1) in the input goes out as (0,0,0),
    // not tracked; --out writes the same, not NaN "tracked".
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("in.mcr");
    let conv = moodcast()
        .args([
            "convert",
            &cli_support::fixture("kinect-v2/Ges01_wavehand.csv"),
        ])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(conv.status.success());
    let text = std::fs::read_to_string(&rec).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Frame 10 (line 12): the head's position (joint 3) becomes null, null, null.
    let l = &mut lines[11];
    let start = l.find("\"positions\":[").unwrap() + 13;
    let mut k = start;
    for _ in 0..3 {
        k += l[k..].find("],").unwrap() + 2;
    }
    let end = k + l[k..].find(']').unwrap() + 1;
    l.replace_range(k..end, "[null,null,null]");
    std::fs::write(&rec, lines.join("\n") + "\n").unwrap();
    let out_file = dir.path().join("sent.mcr");
    let (out, _, joints) = run_to_receiver(&[
        "stream",
        "--source",
        rec.to_str().unwrap(),
        "--emotion",
        "neutral",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (clip, _) = moodcast::formats::read_clip(&out_file, &Default::default()).unwrap();
    let head = clip.frames[10].bodies[0].joints[3];
    println!(
        "as sent: frame 10 head written as {:?} {:?} {}",
        head.position, head.state, head.confidence
    );
    assert_eq!(head.position, glam::DVec3::ZERO);
    assert_eq!(head.state, moodcast::skeleton::TrackingState::NotTracked);
    assert_eq!(head.confidence, 0.0);
    let wire: Vec<_> = joints
        .iter()
        .filter(|m| matches!(m.args.get(1), Some(OscType::String(n)) if n == "Head"))
        .collect();
    let w = &wire[10].args;
    assert_eq!(
        (&w[2], &w[3], &w[4], &w[6]),
        (
            &OscType::Float(0.0),
            &OscType::Float(0.0),
            &OscType::Float(0.0),
            &OscType::Int(0)
        )
    );
    // The frames around it are written as they came.
    let (input, _) = moodcast::formats::read_clip(&rec, &Default::default()).unwrap();
    assert_eq!(clip.frames[9].bodies, input.frames[9].bodies);
    assert_eq!(clip.frames[11].bodies, input.frames[11].bodies);
}

#[test]
fn a_stopped_stream_still_sends_its_last_d_frames() {
    // Ctrl-C mid-stream: the stage's d delayed frames of motion still go out.
    let stats = tempfile::NamedTempFile::new().unwrap();
    let child = moodcast()
        .args([
            "stream",
            "--source",
            &cli_support::fixture("kinect-v2/Ges01_wavehand.csv"),
            "--loop",
            "--emotion",
            "angry",
            "--latency",
            "2",
            "--no-status",
            "--control-port",
            "0",
            "--osc",
            &format!("127.0.0.1:{}", free_port()),
            "--force",
            "--stats-json",
        ])
        .arg(stats.path())
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stats.path()).unwrap()).unwrap();
    let d = s["algorithmic_latency_frames"].as_u64().unwrap();
    let t = &s["telemetry"];
    println!(
        "stopped: d = {d}, captured {}, flushed {}, sent {}",
        t["captured"], t["flushed"], t["sent"]
    );
    assert_eq!(d, 2);
    assert_eq!(t["flushed"].as_u64().unwrap(), d, "{t}");
    assert_eq!(
        t["sent"].as_u64().unwrap(),
        t["captured"].as_u64().unwrap() + d
            - t["dropped_capture"].as_u64().unwrap()
            - t["dropped_process"].as_u64().unwrap(),
        "{t}"
    );
}
