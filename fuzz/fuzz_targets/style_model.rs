//! Style models (`--emotion FILE`, the control port's styles folder, JSON): any bytes
//! must give a model or a `ModelError` naming the file, never a panic; a model that
//! loads resamples onto a stage's bins without a panic either.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::style::model::StyleModel;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match StyleModel::from_json(text, "fuzz-style.json") {
        Ok(m) => {
            for class in m.available_classes() {
                let _ = m.resample(class, 64, 30.0);
            }
        }
        Err(e) => assert!(e.to_string().contains("fuzz-style.json"), "{e}"),
    }
});
