//! Live capture input cost: one OSCeleton frame (a bundle of 15 `/joint` messages, as
//! OSCeleton sends per user per frame) and one KinectV2-OSC frame (25 separate
//! `/bodies/{id}/joints/{name}` datagrams) sent over 127.0.0.1 and assembled into a
//! moodcast frame by the `osc:PORT` source, frame buffers recycled. Includes the UDP send
//! and receive system calls, so it is the whole input path of a live OSC session.
//!
//! `cargo bench --bench capture`

use divan::Bencher;
use divan::counter::ItemsCount;
use moodcast::capture::osc_in::OscSource;
use moodcast::capture::{CaptureConfig, Source};
use moodcast::skeleton::{Frame, KinectJoint};
use rosc::{OscMessage, OscPacket, OscType};
use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;

#[path = "../tests/osc_sender/mod.rs"]
mod osc_sender;

fn main() {
    divan::main();
}

/// One OSCeleton frame of user 1 (normalised coordinates).
fn osceleton_frame() -> Vec<u8> {
    osc_sender::osceleton_bundle(1, |j| [0.4 + 0.01 * j as f32, 0.5, 1.6])
}

#[divan::bench]
fn osceleton_bundle_to_frame(bencher: Bencher) {
    let mut source = OscSource::bind(0, &CaptureConfig::default()).unwrap();
    let to = source.local_addr();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let bundle = osceleton_frame();
    let stop = AtomicBool::new(false);
    let mut frame = Frame::default();
    // Two frames first: from then on every bundle completes a frame at once.
    for _ in 0..2 {
        socket.send_to(&bundle, to).unwrap();
        source.next_frame_into(&stop, &mut frame).unwrap();
    }
    bencher.counter(ItemsCount::new(1usize)).bench_local(|| {
        socket.send_to(&bundle, to).unwrap();
        assert!(source.next_frame_into(&stop, &mut frame).unwrap());
    });
}

#[divan::bench]
fn kinect_v2_osc_25_datagrams_to_frame(bencher: Bencher) {
    let mut source = OscSource::bind(0, &CaptureConfig::default()).unwrap();
    let to = source.local_addr();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let datagrams: Vec<Vec<u8>> = KinectJoint::ALL
        .iter()
        .map(|k| {
            rosc::encoder::encode(&OscPacket::Message(OscMessage {
                addr: format!("/bodies/72057594037928123/joints/{}", k.name()),
                args: vec![
                    OscType::Float(0.1),
                    OscType::Float(0.2),
                    OscType::Float(2.0),
                    OscType::String("Tracked".into()),
                ],
            }))
            .unwrap()
        })
        .collect();
    let stop = AtomicBool::new(false);
    let mut frame = Frame::default();
    for _ in 0..2 {
        for d in &datagrams {
            socket.send_to(d, to).unwrap();
        }
        source.next_frame_into(&stop, &mut frame).unwrap();
    }
    bencher.counter(ItemsCount::new(1usize)).bench_local(|| {
        for d in &datagrams {
            socket.send_to(d, to).unwrap();
        }
        assert!(source.next_frame_into(&stop, &mut frame).unwrap());
    });
}
