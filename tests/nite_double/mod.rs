//! Builds the NiTE2 test double (`nite_double.c`) with the system C compiler and lays out
//! a NiTE "Redist" folder around it: `libNiTE2.so`, `NiTE2/s.dat`, `NiTE2/h.dat` and the
//! double's `NiTE2/double.conf`. Each test gets its own folder (and so its own copy of
//! the library, loaded separately, with its own state). Also reads the scene the double
//! plays (`fixture.txt`) so that tests can compare what arrives with what was played.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The folder of this module's files.
pub fn source_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/nite_double")
}

/// The scene file the double plays.
pub fn fixture_path() -> PathBuf {
    source_dir().join("fixture.txt")
}

/// Compiles the double once per test process; returns the built library.
pub fn library() -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
                .join(format!("nite_double_{}", std::process::id()));
            std::fs::create_dir_all(&out_dir).expect("create the double's build folder");
            let out = out_dir.join("libNiTE2.so");
            let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
            let status = std::process::Command::new(&cc)
                .args([
                    "-shared", "-fPIC", "-O1", "-pthread", "-Wall", "-Werror", "-o",
                ])
                .arg(&out)
                .arg(source_dir().join("nite_double.c"))
                .status()
                .unwrap_or_else(|e| {
                    panic!("cannot run the C compiler `{cc}` (install gcc or clang): {e}")
                });
            assert!(status.success(), "{cc} failed to build the NiTE2 double");
            out
        })
        .clone()
}

/// A NiTE Redist folder holding a fresh copy of the double and its configuration.
pub struct Redist {
    pub dir: tempfile::TempDir,
}

impl Redist {
    /// `conf`: extra lines of double.conf (rate_hz, faults, ...); the fixture line is added.
    pub fn new(conf: &str) -> Redist {
        Self::with_data(conf, true)
    }

    /// Like [`Redist::new`]; `with_data: false` leaves out NiTE2/s.dat, as a broken install.
    pub fn with_data(conf: &str, with_data: bool) -> Redist {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::copy(library(), dir.path().join("libNiTE2.so")).expect("copy the double");
        let data = dir.path().join("NiTE2");
        std::fs::create_dir(&data).expect("NiTE2/");
        if with_data {
            std::fs::write(data.join("s.dat"), b"double").expect("s.dat");
            std::fs::write(data.join("h.dat"), b"double").expect("h.dat");
        }
        std::fs::write(
            data.join("double.conf"),
            format!("fixture {}\n{conf}\n", fixture_path().display()),
        )
        .expect("double.conf");
        Redist { dir }
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    pub fn library(&self) -> PathBuf {
        self.dir.path().join("libNiTE2.so")
    }

    /// The double's test hooks (the same loaded instance moodcast uses: same path).
    pub fn hooks(&self) -> Hooks {
        // SAFETY: loads the double built above; its hooks are plain C functions.
        let lib = unsafe { libloading::Library::new(self.library()) }.expect("load the double");
        Hooks { lib }
    }
}

/// Counters the double keeps (test-only symbols, not NiTE API).
pub struct Hooks {
    lib: libloading::Library,
}

impl Hooks {
    fn int(&self, name: &str) -> i32 {
        // SAFETY: `int name(void)` in nite_double.c.
        unsafe {
            let f: libloading::Symbol<unsafe extern "C" fn() -> i32> =
                self.lib.get(name.as_bytes()).expect("hook");
            f()
        }
    }

    /// Frames allocated and not yet released by every reference holder.
    pub fn frames_alive(&self) -> i32 {
        self.int("nite_double_frames_alive")
    }
    /// niteInitialize calls not yet balanced by niteShutdown.
    pub fn sessions(&self) -> i32 {
        self.int("nite_double_sessions")
    }
    pub fn trackers_alive(&self) -> i32 {
        self.int("nite_double_trackers_alive")
    }
    pub fn trackers_created(&self) -> i32 {
        self.int("nite_double_trackers_created")
    }
    pub fn skeletons_started(&self) -> i32 {
        self.int("nite_double_skeletons_started")
    }
    pub fn by_device_calls(&self) -> i32 {
        self.int("nite_double_by_device_calls")
    }
    pub fn smoothing(&self) -> f32 {
        // SAFETY: `float nite_double_smoothing(void)`.
        unsafe {
            let f: libloading::Symbol<unsafe extern "C" fn() -> f32> =
                self.lib.get(b"nite_double_smoothing").expect("hook");
            f()
        }
    }
}

/// One user of one scene frame: 15 joints × (x, y, z mm, confidence, qx, qy, qz, qw, qc).
#[derive(Debug, Clone)]
pub struct SceneUser {
    pub id: u32,
    pub joints: Vec<[f32; 9]>,
}

/// One frame of the scene.
#[derive(Debug, Clone)]
pub struct SceneFrame {
    pub timestamp_us: u64,
    pub users: Vec<SceneUser>,
}

/// The scene the double plays.
pub fn scene() -> Vec<SceneFrame> {
    let text = std::fs::read_to_string(fixture_path()).expect("fixture.txt");
    let mut frames: Vec<SceneFrame> = Vec::new();
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("frame") => frames.push(SceneFrame {
                timestamp_us: words
                    .next()
                    .and_then(|w| w.parse().ok())
                    .expect("frame timestamp"),
                users: Vec::new(),
            }),
            Some("user") => {
                let id = words.next().and_then(|w| w.parse().ok()).expect("user id");
                let numbers: Vec<f32> = words.map(|w| w.parse().expect("number")).collect();
                assert_eq!(numbers.len(), 15 * 9, "user line of fixture.txt");
                let joints = numbers
                    .chunks(9)
                    .map(|c| {
                        let mut j = [0.0; 9];
                        j.copy_from_slice(c);
                        j
                    })
                    .collect();
                frames
                    .last_mut()
                    .expect("user before frame")
                    .users
                    .push(SceneUser { id, joints });
            }
            _ => {}
        }
    }
    frames
}
