//! The `osc:PORT` source's datagram handling (OSCeleton and KinectV2-OSC messages, any
//! bundle nesting): any bytes must be counted as a datagram and either assemble joints or
//! be counted malformed or ignored, never a panic or a stack overflow.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::capture::CaptureConfig;
use moodcast::capture::osc_in::OscSource;
use std::cell::RefCell;

thread_local! {
    // One source (one bound socket) for the whole run; its state carries over between
    // inputs, as a live sender's would.
    static SOURCE: RefCell<OscSource> =
        RefCell::new(OscSource::bind(0, &CaptureConfig::default()).expect("binding 127.0.0.1:0"));
}

fuzz_target!(|data: &[u8]| {
    SOURCE.with(|s| {
        let mut s = s.borrow_mut();
        let before = s.stats().datagrams;
        s.handle_bytes(data);
        assert_eq!(s.stats().datagrams, before + 1);
        assert!(s.ready_frames() <= 8);
    });
});
