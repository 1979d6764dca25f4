//! Datagram sizes and rate limits: no datagram over 1472 bytes for a full 25-joint VMC
//! frame or for six bodies in any schema; `every` and `max_rate_hz` hold on a real
//! socket; several targets at once each get their own stream.

mod osc_support;

use moodcast::sink::osc::MAX_DATAGRAM;
use moodcast::sink::{self, FrameEncoder, SCHEMAS, SinkConfig};
use moodcast::skeleton::Skeleton;
use osc_support::{decode_rosc, frames};
use std::net::UdpSocket;
use std::time::Duration;

/// Flags that make every schema send as much as it can per frame.
const FULLEST: &[&str] = &[
    "moodcast",
    "osceleton,osceleton.confidence=true,osceleton.min_confidence=0",
    "vmc",
    "vrchat,vrchat.trackers=[\"hip\",\"chest\",\"left_foot\",\"right_foot\",\"left_knee\",\"right_knee\",\"left_elbow\",\"right_elbow\",\"head\"]",
    // (rosc only decodes addresses with a leading slash; one byte more per message.)
    "nimate,nimate.orientation=true,nimate.user_suffix=true,nimate.slash=true,bodies=all,bundles=true",
];

#[test]
fn no_datagram_exceeds_1472_bytes_for_six_bodies_in_any_schema() {
    assert_eq!(FULLEST.len(), SCHEMAS.len());
    let sk = Skeleton::kinect_v2();
    let six = frames(20, 6);
    for flag in FULLEST {
        let mut e =
            FrameEncoder::new(&SinkConfig::parse_flag(&format!("127.0.0.1:9,{flag}")).unwrap())
                .unwrap();
        let mut largest = 0;
        let mut datagrams = 0;
        for f in &six {
            let p = e.encode(f, &sk).unwrap();
            assert_eq!(p.oversized(), 0, "{flag}");
            for d in p.iter() {
                largest = largest.max(d.len());
                datagrams += 1;
            }
            // Every datagram decodes on its own (a split never cuts a message).
            assert!(!decode_rosc(p.iter()).is_empty());
        }
        eprintln!(
            "{flag}: {datagrams} datagrams for 20 frames of 6 bodies, largest {largest} bytes"
        );
        assert!(largest <= MAX_DATAGRAM, "{flag}: {largest} bytes");
    }
}

#[test]
fn a_full_vmc_frame_is_split_under_the_limit_and_keeps_every_bone() {
    let sk = Skeleton::kinect_v2();
    let mut e = FrameEncoder::new(&SinkConfig::parse_flag("127.0.0.1:39539,vmc").unwrap()).unwrap();
    let f = &frames(1, 1)[0];
    assert_eq!(f.bodies[0].joints.len(), 25);
    let p = e.encode(f, &sk).unwrap();
    assert!(p.len() >= 2, "about 2 KB does not fit one datagram");
    assert!(
        p.iter()
            .all(|d| d.len() <= MAX_DATAGRAM && d.starts_with(b"#bundle"))
    );
    let msgs = decode_rosc(p.iter());
    assert_eq!(
        msgs.iter()
            .filter(|m| m.addr == "/VMC/Ext/Bone/Pos")
            .count(),
        22
    );
    // Every bundle of the frame carries the same timetag: the capture time.
    let tags: std::collections::BTreeSet<_> = msgs.iter().map(|m| m.timetag).collect();
    assert_eq!(tags.len(), 1);
}

/// Counts `/moodcast/frame` messages arriving on `rx` until 500 ms pass without any.
fn count_frames(rx: UdpSocket) -> usize {
    rx.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut buf = [0u8; 2048];
    let mut n = 0;
    while let Ok(len) = rx.recv(&mut buf) {
        n += decode_rosc(std::iter::once(&buf[..len]))
            .iter()
            .filter(|m| m.addr == "/moodcast/frame")
            .count();
    }
    n
}

#[test]
fn rate_limits_hold_on_real_sockets_and_targets_are_independent() {
    let sk = Skeleton::kinect_v2();
    // 90 frames at 30 Hz (3 s of frame time).
    let frames = frames(90, 1);
    let rx: Vec<UdpSocket> = (0..3)
        .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
        .collect();
    let port = |i: usize| rx[i].local_addr().unwrap().port();
    let configs = [
        SinkConfig::parse_flag(&format!("127.0.0.1:{},moodcast", port(0))).unwrap(),
        SinkConfig::parse_flag(&format!("127.0.0.1:{},moodcast,max_rate_hz=10", port(1))).unwrap(),
        SinkConfig::parse_flag(&format!(
            "127.0.0.1:{},moodcast,every=3,max_rate_hz=5",
            port(2)
        ))
        .unwrap(),
    ];
    let mut sinks = sink::build_all(&configs).unwrap();
    // Receive while sending, so that no socket buffer overflows.
    let counters: Vec<_> = rx
        .into_iter()
        .map(|r| std::thread::spawn(move || count_frames(r)))
        .collect();
    for f in &frames {
        for s in &mut sinks {
            s.send(f, &sk);
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    let got: Vec<usize> = counters.into_iter().map(|t| t.join().unwrap()).collect();
    assert_eq!(got[0], 90);
    assert!((29..=31).contains(&got[1]), "10 Hz over 3 s: {}", got[1]);
    assert!(
        (15..=16).contains(&got[2]),
        "every 3rd frame, at most 5 Hz: {}",
        got[2]
    );
    let st: Vec<_> = sinks.iter().map(|s| s.stats()).collect();
    assert_eq!(st[1].rate_limited + got[1] as u64, 90);
    assert_eq!(st[2].rate_limited + got[2] as u64, 90);
    assert!(st.iter().all(|s| s.frames == 90 && s.send_errors == 0));
}
