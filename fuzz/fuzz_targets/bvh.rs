//! BVH reader: any bytes must give a clip or a `FormatError` naming the input, never a
//! panic, an abort or unbounded memory.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::formats::{ReadOptions, bvh};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = bvh::parse(&text, "fuzz.bvh", &ReadOptions::default()) {
        assert!(e.to_string().starts_with("fuzz.bvh"));
    }
});
