//! Joint maps (`--joint-map FILE`, TOML): any bytes must give a map or a `JointMapError`
//! naming the file, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::skeleton::JointMap;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(e) = JointMap::parse(text, "fuzz-map.toml") {
        assert!(e.to_string().contains("fuzz-map.toml"), "{e}");
    }
});
