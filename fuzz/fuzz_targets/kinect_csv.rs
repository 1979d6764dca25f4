//! Kinect v2 CSV reader and the wide CSV export reader (both behind `.csv`): any bytes
//! must give a clip or a `FormatError` naming the input, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::formats::{csv_export, kinect_csv};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = kinect_csv::parse(&text, "fuzz.csv") {
        assert!(e.to_string().starts_with("fuzz.csv"));
    }
    if let Err(e) = csv_export::parse(&text, "export.csv") {
        assert!(e.to_string().starts_with("export.csv"));
    }
});
