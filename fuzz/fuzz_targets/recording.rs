//! `.mcr` recording reader: any bytes must give a clip or a `FormatError` naming the
//! input, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::formats::recording;

fuzz_target!(|data: &[u8]| {
    if let Err(e) = recording::parse(data, "fuzz.mcr") {
        assert!(e.to_string().starts_with("fuzz.mcr"));
    }
});
