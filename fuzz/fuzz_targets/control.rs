//! The control port's datagram parser (`/moodcast/emotion s`, `/moodcast/intensity f`,
//! `/moodcast/bypass i`, the performer's `/moodcast/calibrate`, `/moodcast/smoothing f`
//! and the rest, in bundles or not): any bytes must give commands and/or counted
//! problems, never a panic or a stack overflow; every intensity is in 0..=2 and every
//! smoothing knob in 0..=1.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::control::parse_datagram;
use moodcast::pipeline::ControlCommand;
use moodcast::post::calibration::PerformerCommand;

fuzz_target!(|data: &[u8]| {
    let (mut commands, mut performer, mut problems) = (Vec::new(), Vec::new(), Vec::new());
    parse_datagram(data, &mut commands, &mut performer, &mut problems);
    for c in &performer {
        if let PerformerCommand::Smoothing(k) = c {
            assert!((0.0..=1.0).contains(k), "{k}");
        }
    }
    for c in &commands {
        if let ControlCommand::Intensity(a) = c {
            assert!((0.0..=2.0).contains(a), "{a}");
        }
    }
    for p in &problems {
        assert!(!p.to_string().is_empty());
    }
});
