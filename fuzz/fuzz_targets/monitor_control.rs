//! The monitor page's control messages (`POST /control` and WebSocket text: JSON such as
//! `{"emotion":"sad"}`, `{"intensity":0.5}`, `{"bypass":true}`, turned into the control
//! port's OSC messages and validated by it): any bytes give a command or a problem that
//! says why, never a panic; every intensity is in 0..=2, every emotion a non-empty name.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::monitor::message::parse_control;
use moodcast::pipeline::ControlCommand;

fuzz_target!(|data: &[u8]| {
    match parse_control(data) {
        Ok(ControlCommand::Intensity(a)) => assert!((0.0..=2.0).contains(&a), "{a}"),
        Ok(ControlCommand::Emotion(e)) => assert!(!e.trim().is_empty()),
        Ok(ControlCommand::Bypass(_)) => {}
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
