//! Smoothing set live from the monitor page in a real browser (headless Chromium over
//! WebDriver): the smoothing slider moved to 1 makes the sent frames smoothed from at most
//! two frames after the change (the native schema names the knob a frame was smoothed
//! with, `/moodcast/smoothing f`), the right wrist's jerk (third difference, m/s³) drops,
//! and the page shows the latency the smoothing adds as measured on the motion (ms).
//! Without Chromium it skips, saying why.

mod browser_support;
mod monitor_support;

use browser_support::Browser;
use glam::DVec3;
use monitor_support::{Receiver, Stream};
use rosc::{OscPacket, OscType};
use serde_json::json;
use std::net::UdpSocket;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// One frame as the native schema sent it.
#[derive(Debug, Clone)]
struct Sent {
    at: Instant,
    time_s: f64,
    wrist: Option<DVec3>,
    smoothing: Option<f32>,
}

/// Reads the native schema's frames into `frames`.
fn receive(socket: UdpSocket, frames: Arc<Mutex<Vec<Sent>>>) {
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut buf = vec![0u8; 65536];
    loop {
        let Ok(n) = socket.recv(&mut buf) else {
            if Arc::strong_count(&frames) == 1 {
                return;
            }
            continue;
        };
        let at = Instant::now();
        let Ok((_, packet)) = rosc::decoder::decode_udp(&buf[..n]) else {
            continue;
        };
        let mut pending = vec![packet];
        let mut messages = Vec::new();
        while let Some(p) = pending.pop() {
            match p {
                OscPacket::Bundle(b) => pending.extend(b.content.into_iter().rev()),
                OscPacket::Message(m) => messages.push(m),
            }
        }
        let mut frames = frames.lock().unwrap();
        for m in messages {
            match (m.addr.as_str(), m.args.as_slice()) {
                ("/moodcast/frame", [_, OscType::Double(t), _]) => frames.push(Sent {
                    at,
                    time_s: *t,
                    wrist: None,
                    smoothing: None,
                }),
                ("/moodcast/smoothing", [OscType::Float(k)]) => {
                    if let Some(f) = frames.last_mut() {
                        f.smoothing = Some(*k);
                    }
                }
                (
                    "/moodcast/joint",
                    [
                        _,
                        OscType::String(name),
                        OscType::Float(x),
                        OscType::Float(y),
                        OscType::Float(z),
                        ..,
                    ],
                ) if name == "WristRight" => {
                    if let Some(f) = frames.last_mut() {
                        f.wrist = Some(DVec3::new(*x as f64, *y as f64, *z as f64));
                    }
                }
                _ => {}
            }
        }
    }
}

/// The median |jerk| of the wrist over `frames`, m/s³ (third differences of frames at a
/// steady period; a pair across a gap or the loop's seam is skipped).
fn median_jerk(frames: &[Sent]) -> f64 {
    let mut j: Vec<f64> = frames
        .windows(4)
        .filter_map(|w| {
            let dt = (w[3].time_s - w[0].time_s) / 3.0;
            let steady = w
                .windows(2)
                .all(|p| (p[1].time_s - p[0].time_s - dt).abs() < 0.005);
            let [a, b, c, d] = [w[0].wrist?, w[1].wrist?, w[2].wrist?, w[3].wrist?];
            let jerk = (d - 3.0 * c + 3.0 * b - a).length() / dt.powi(3);
            (steady && dt > 0.0 && jerk < 1e4).then_some(jerk)
        })
        .collect();
    assert!(j.len() > 10, "{} usable windows", j.len());
    j.sort_by(f64::total_cmp);
    j[j.len() / 2]
}

#[test]
fn smoothing_set_on_the_page_changes_the_motion_within_two_frames() {
    let Some(browser) = Browser::start(1280, 900) else {
        return;
    };
    let mine = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = mine.local_addr().unwrap().port();
    let frames = Arc::new(Mutex::new(Vec::new()));
    {
        let frames = frames.clone();
        std::thread::spawn(move || receive(mine, frames));
    }
    let rx = Receiver::start();
    let source = moodcast::testdata::fixtures()
        .join("kinect-v2/Ges01_wavehand.csv")
        .display()
        .to_string();
    let target = format!("127.0.0.1:{port}");
    let stream = Stream::start(
        &[
            "--source",
            &source,
            "--loop",
            "--no-glitch-filter",
            "--osc",
            &target,
        ],
        &rx,
    );
    browser.goto(&stream.url());
    assert!(
        browser.wait_for(
            "const m = window.moodcastMonitor; return !!m && m.statusReceived >= 1 && !document.getElementById('smoothing').disabled;",
            Duration::from_secs(20),
        ),
        "the smoothing slider never came alive"
    );
    std::thread::sleep(Duration::from_millis(2500));
    let changed = Instant::now();
    browser.exec(
        "const k = document.getElementById('smoothing'); k.value = '1'; k.dispatchEvent(new Event('change'));",
        json!([]),
    );
    assert!(
        browser.wait_for(
            "return /\\+\\d+ ms latency \\(measured\\)/.test(document.getElementById('smoothing-latency').textContent);",
            Duration::from_secs(10),
        ),
        "the page never showed the measured latency: {}",
        browser.text("#smoothing-latency")
    );
    std::thread::sleep(Duration::from_millis(2500));
    let shown = browser.text("#smoothing-latency");
    let status = stream.status();
    let _ = stream.interrupt();
    let frames = frames.lock().unwrap().clone();
    let first_after = frames.iter().position(|f| f.at >= changed).unwrap();
    let first_smoothed = frames.iter().position(|f| f.smoothing.is_some()).unwrap();
    assert!(
        frames[..first_smoothed]
            .iter()
            .all(|f| f.smoothing.is_none())
    );
    let rate = 30.0;
    let window = (1.5 * rate) as usize;
    let before = median_jerk(&frames[first_after.saturating_sub(window)..first_after]);
    let settled = first_smoothed + (0.5 * rate) as usize;
    let after = median_jerk(&frames[settled..(settled + window).min(frames.len())]);
    eprintln!(
        "smoothing 0 -> 1 from the page: the first frame sent after the change is #{first_after}, the first smoothed #{first_smoothed} ({} frames later); wrist jerk (median |third difference|) {before:.1} m/s³ before, {after:.1} after; the page shows {shown:?} (status: {} ms)",
        first_smoothed as i64 - first_after as i64,
        status["smoothing_ms"]
    );
    assert!(
        first_smoothed <= first_after + 2,
        "{first_after} {first_smoothed}"
    );
    assert!(after < 0.5 * before, "{before} -> {after}");
    let ms = status["smoothing_ms"].as_f64().unwrap();
    assert!(ms > 0.0 && ms < 1000.0, "{ms}");
}
