//! Finds the OpenNI2 headers and library with pkg-config (`libopenni2`, Debian/Ubuntu
//! package `libopenni2-dev`) and generates the bindings with bindgen in C++ mode.
//!
//! Overrides, for an OpenNI2 SDK unpacked by hand (e.g. the Orbbec or structure.io
//! builds): `OPENNI2_INCLUDE` (folder holding OniCAPI.h) and `OPENNI2_REDIST` (folder
//! holding libOpenNI2.so).

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=wrapper.hpp");
    println!("cargo:rerun-if-env-changed=OPENNI2_INCLUDE");
    println!("cargo:rerun-if-env-changed=OPENNI2_REDIST");

    let include_dirs = match (
        env::var_os("OPENNI2_INCLUDE"),
        env::var_os("OPENNI2_REDIST"),
    ) {
        (Some(include), Some(redist)) => {
            println!(
                "cargo:rustc-link-search=native={}",
                PathBuf::from(redist).display()
            );
            println!("cargo:rustc-link-lib=dylib=OpenNI2");
            vec![PathBuf::from(include)]
        }
        _ => match pkg_config::Config::new()
            .atleast_version("2.2")
            .probe("libopenni2")
        {
            Ok(lib) => lib.include_paths,
            Err(e) => {
                eprintln!(
                    "openni2-sys: OpenNI2 not found with pkg-config ({e}).\n\
                     Install it: `sudo apt install libopenni2-dev libclang-dev clang pkg-config` \
                     (Debian/Ubuntu), or set OPENNI2_INCLUDE and OPENNI2_REDIST to an unpacked \
                     OpenNI2 SDK. moodcast builds without it unless the `kinect` feature is on."
                );
                std::process::exit(1);
            }
        },
    };

    let mut builder = bindgen::Builder::default()
        .header("wrapper.hpp")
        .clang_arg("-xc++")
        .clang_arg("-std=c++11")
        .allowlist_function("oni.*")
        .allowlist_type("Oni.*|_Oni.*")
        // The C++ `openni::Device` object (header-only class over the C handle), laid out
        // as the header declares it: NiTE2's `niteInitializeUserTrackerByDevice` takes a
        // pointer to one. Its playback helper is only ever null here, so it stays opaque.
        .allowlist_type("openni::Device")
        .opaque_type("openni::PlaybackControl")
        .allowlist_var("ONI_.*|MOODCAST_ONI_.*|XN_.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .prepend_enum_name(false)
        .derive_default(true)
        .derive_debug(true)
        .layout_tests(true)
        .generate_comments(true)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()));
    for dir in &include_dirs {
        builder = builder.clang_arg(format!("-I{}", dir.display()));
    }
    let bindings = builder.generate().unwrap_or_else(|e| {
        eprintln!(
            "openni2-sys: bindgen could not parse OniCAPI.h ({e}). bindgen needs libclang: \
             `sudo apt install libclang-dev clang`."
        );
        std::process::exit(1);
    });
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("bindings.rs");
    bindings
        .write_to_file(&out)
        .unwrap_or_else(|e| panic!("openni2-sys: cannot write {}: {e}", out.display()));
}
