//! `--config` TOML: any bytes must give a configuration or a `ConfigError` naming the
//! file, never a panic; a configuration that parses also validates.
#![no_main]

use libfuzzer_sys::fuzz_target;
use moodcast::config::Config;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Config::from_toml(text, "fuzz.toml") {
        Ok(c) => assert!(c.validate().is_ok()),
        Err(e) => assert!(e.to_string().starts_with("fuzz.toml"), "{e}"),
    }
});
