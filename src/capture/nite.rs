//! NiTE2 (PrimeSense's skeleton tracker, NiTE 2.2) loaded at run time with libloading,
//! called through the `#[repr(C)]` declarations of [`super::nite_abi`].
//!
//! Where the library comes from, in order: `capture.nite2_path` (the file, or the folder
//! holding `libNiTE2.so`), else `$NITE2_REDIST64` (what NiTE's `install.sh` writes into
//! `NiTEDevEnvironment`), else the dynamic loader's search path (`LD_LIBRARY_PATH`,
//! `ld.so.cache`). A loaded NiTE2 stays loaded for the life of the process: its worker
//! threads and static destructors must never run after the code is unmapped.
//!
//! NiTE2 reads its trained data (`NiTE2/s.dat`, `NiTE2/h.dat`, ...) relative to the
//! *working directory* when a user tracker is created ("Could not find data file
//! ./NiTE2/s.dat"). moodcast uses the working directory if it has a `NiTE2/` folder, else
//! changes into the folder of `libNiTE2.so` (NiTE's `Redist/`, which has one) for the
//! duration of `niteInitialize` and `niteInitializeUserTracker*` only, under a process-wide
//! lock, and changes back. Paths that other threads open during those calls must be
//! absolute (the CLI resolves its paths before starting a source).

use super::nite_abi::*;
use super::openni;
use std::collections::HashMap;
use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::time::Duration;

/// The file name NiTE2 ships as on Linux.
pub const LIBRARY_NAME: &str = "libNiTE2.so";

/// The file NiTE2 reads relative to the working directory when a tracker is created.
pub const DATA_FILE: &str = "NiTE2/s.dat";

/// What to do when NiTE2 is missing (shown by `moodcast devices` and `--source kinect`).
pub const INSTALL_HINTS: &str = "\
NiTE2 is PrimeSense's proprietary skeleton tracker; it is not packaged by any distribution.
  1. Unpack NiTE-Linux-x64-2.2 (NiTE-Linux-x64-2.2.tar.bz2, from a mirror of the PrimeSense/OpenNI downloads)
     and run its install.sh; it writes NiTEDevEnvironment with NITE2_REDIST64=<...>/Redist.
  2. Tell moodcast where it is: `export NITE2_REDIST64=/path/to/NiTE-Linux-x64-2.2/Redist`,
     or set `nite2_path = \"/path/to/NiTE-Linux-x64-2.2/Redist\"` under [capture] in your config.
     That Redist folder holds libNiTE2.so, NiTE.ini and the NiTE2/ data folder (s.dat, h.dat).
  3. libNiTE2.so needs libOpenNI2.so: `sudo apt install libopenni2-dev` (or put an OpenNI2 Redist on LD_LIBRARY_PATH).
Without NiTE2, feed moodcast from another tracker over OSC: `--source osc:7110` (OSCeleton, KinectV2-OSC).";

/// An error loading or calling NiTE2.
#[derive(Debug, thiserror::Error)]
pub enum NiteError {
    #[error("NiTE2 not found ({tried}).\n{INSTALL_HINTS}")]
    NotFound { tried: String },
    #[error("{path}: not a NiTE 2.2 library: symbol {symbol} missing ({error})")]
    MissingSymbol {
        path: String,
        symbol: &'static str,
        error: String,
    },
    #[error(
        "NiTE2's data (NiTE2/s.dat, h.dat) is in none of: {looked}. The NiTE2/ folder ships in NiTE's Redist \
         folder beside libNiTE2.so; point capture.nite2_path or NITE2_REDIST64 at that folder, or run moodcast from it."
    )]
    DataMissing { looked: String },
    #[error("cannot change the working directory to {dir} for NiTE2's data: {error}")]
    WorkingDirectory { dir: String, error: String },
    #[error("NiTE2 {call} failed: {status}{hint}")]
    Call {
        call: &'static str,
        status: &'static str,
        hint: &'static str,
    },
    #[error("NiTE2 returned a malformed frame: {0}")]
    MalformedFrame(String),
}

/// The name of a `NiteStatus`.
pub fn status_name(status: NiteStatus) -> &'static str {
    match status {
        NITE_STATUS_OK => "NITE_STATUS_OK",
        NITE_STATUS_ERROR => "NITE_STATUS_ERROR",
        NITE_STATUS_BAD_USER_ID => "NITE_STATUS_BAD_USER_ID",
        NITE_STATUS_OUT_OF_FLOW => "NITE_STATUS_OUT_OF_FLOW",
        _ => "unknown NiteStatus",
    }
}

fn call_error(call: &'static str, status: NiteStatus, hint: &'static str) -> NiteError {
    NiteError::Call {
        call,
        status: status_name(status),
        hint,
    }
}

/// The NiTE 2.2 entry points moodcast uses, resolved from the loaded library.
#[derive(Clone, Copy)]
struct Api {
    initialize: NiteInitializeFn,
    shutdown: NiteShutdownFn,
    get_version: NiteGetVersionFn,
    initialize_user_tracker: NiteInitializeUserTrackerFn,
    initialize_user_tracker_by_device: NiteInitializeUserTrackerByDeviceFn,
    shutdown_user_tracker: NiteShutdownUserTrackerFn,
    start_skeleton_tracking: NiteStartSkeletonTrackingFn,
    stop_skeleton_tracking: NiteStopSkeletonTrackingFn,
    set_skeleton_smoothing: NiteSetSkeletonSmoothingFn,
    register_callbacks: NiteRegisterUserTrackerCallbacksFn,
    unregister_callbacks: NiteUnregisterUserTrackerCallbacksFn,
    read_frame: NiteReadUserTrackerFrameFn,
    release_frame: NiteUserTrackerFrameReleaseFn,
}

/// A loaded NiTE2 library (shared; never unloaded).
pub struct NiteLibrary {
    api: Api,
    /// The file that was loaded, when known.
    path: Option<PathBuf>,
    /// How many [`NiteSession`]s are open: `niteInitialize` at the first, `niteShutdown`
    /// after the last.
    sessions: Mutex<usize>,
}

impl std::fmt::Debug for NiteLibrary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NiteLibrary")
            .field("path", &self.path)
            .finish()
    }
}

/// The NiTE version (`niteGetVersion`).
pub type Version = NiteVersion;

impl std::fmt::Display for NiteVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}.{}.{}.{}",
            self.major, self.minor, self.maintenance, self.build
        )
    }
}

/// Where to look for the library, from `capture.nite2_path` and the environment.
pub fn candidates(nite2_path: &str) -> Vec<PathBuf> {
    let as_file = |p: PathBuf| if p.is_dir() { p.join(LIBRARY_NAME) } else { p };
    if !nite2_path.trim().is_empty() {
        return vec![as_file(PathBuf::from(nite2_path.trim()))];
    }
    let mut out = Vec::new();
    for var in ["NITE2_REDIST64", "NITE2_REDIST"] {
        if let Some(dir) = std::env::var_os(var).filter(|v| !v.is_empty()) {
            out.push(as_file(PathBuf::from(dir)));
        }
    }
    // A bare name: the dynamic loader searches LD_LIBRARY_PATH and ld.so.cache.
    out.push(PathBuf::from(LIBRARY_NAME));
    out
}

/// Loaded libraries by the path they were asked for, so that each is loaded (and
/// resolved) once per process.
fn loaded() -> &'static Mutex<HashMap<PathBuf, Arc<NiteLibrary>>> {
    static LOADED: OnceLock<Mutex<HashMap<PathBuf, Arc<NiteLibrary>>>> = OnceLock::new();
    LOADED.get_or_init(|| Mutex::new(HashMap::new()))
}

impl NiteLibrary {
    /// Loads NiTE2 from the first of [`candidates`] that loads. `nite2_path` is
    /// `capture.nite2_path` (empty: environment, then search path).
    pub fn load(nite2_path: &str) -> Result<Arc<NiteLibrary>, NiteError> {
        let mut tried = Vec::new();
        for candidate in candidates(nite2_path) {
            let key = candidate
                .canonicalize()
                .unwrap_or_else(|_| candidate.clone());
            let mut cache = loaded().lock().unwrap_or_else(|e| e.into_inner());
            if let Some(lib) = cache.get(&key) {
                return Ok(lib.clone());
            }
            match Self::load_one(&candidate) {
                Ok(lib) => {
                    let lib = Arc::new(lib);
                    cache.insert(key, lib.clone());
                    return Ok(lib);
                }
                Err(LoadError::Open(e)) => tried.push(format!("{}: {e}", candidate.display())),
                Err(LoadError::Nite(e)) => return Err(e),
            }
        }
        let source = if nite2_path.trim().is_empty() {
            "NITE2_REDIST64 unset or wrong, and not on the library search path"
        } else {
            "from capture.nite2_path"
        };
        Err(NiteError::NotFound {
            tried: format!("{source}; tried {}", tried.join("; ")),
        })
    }

    fn load_one(candidate: &Path) -> Result<NiteLibrary, LoadError> {
        // SAFETY: loading runs the library's initialisers; NiTE2's only set up its own
        // state. This is the documented way to use NiTE2 (a shared library).
        let lib = unsafe { libloading::Library::new(candidate) }
            .map_err(|e| LoadError::Open(e.to_string()))?;
        // Never unloaded (see the module docs).
        let lib: &'static libloading::Library = Box::leak(Box::new(lib));
        let path = if candidate.components().count() > 1 {
            Some(
                candidate
                    .canonicalize()
                    .unwrap_or_else(|_| candidate.to_path_buf()),
            )
        } else {
            mapped_path(LIBRARY_NAME)
        };
        let shown = path
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| candidate.display().to_string());
        macro_rules! sym {
            ($name:literal) => {{
                // SAFETY: the symbol is declared by NiteCAPI.h with exactly this C
                // signature (see nite_abi); the library stays loaded forever.
                match unsafe { lib.get(concat!($name, "\0").as_bytes()) } {
                    Ok(s) => *s,
                    Err(e) => {
                        return Err(LoadError::Nite(NiteError::MissingSymbol {
                            path: shown.clone(),
                            symbol: $name,
                            error: e.to_string(),
                        }));
                    }
                }
            }};
        }
        let api = Api {
            initialize: sym!("niteInitialize"),
            shutdown: sym!("niteShutdown"),
            get_version: sym!("niteGetVersion"),
            initialize_user_tracker: sym!("niteInitializeUserTracker"),
            initialize_user_tracker_by_device: sym!("niteInitializeUserTrackerByDevice"),
            shutdown_user_tracker: sym!("niteShutdownUserTracker"),
            start_skeleton_tracking: sym!("niteStartSkeletonTracking"),
            stop_skeleton_tracking: sym!("niteStopSkeletonTracking"),
            set_skeleton_smoothing: sym!("niteSetSkeletonSmoothing"),
            register_callbacks: sym!("niteRegisterUserTrackerCallbacks"),
            unregister_callbacks: sym!("niteUnregisterUserTrackerCallbacks"),
            read_frame: sym!("niteReadUserTrackerFrame"),
            release_frame: sym!("niteUserTrackerFrameRelease"),
        };
        Ok(NiteLibrary {
            api,
            path,
            sessions: Mutex::new(0),
        })
    }

    /// The file that was loaded, when known.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// `niteGetVersion` (needs no initialization).
    pub fn version(&self) -> NiteVersion {
        // SAFETY: NiteCAPI.h: `NiteVersion niteGetVersion();`, no preconditions.
        unsafe { (self.api.get_version)() }
    }

    /// The folder to run NiTE2's initialization in: `None` when the working directory has
    /// `NiTE2/s.dat`, else the library's folder when it has one. (The working directory
    /// can change under another thread's [`NiteLibrary::in_data_dir`]; NiTE2 calls go
    /// through that, which decides under its lock.)
    pub fn data_dir(&self) -> Result<Option<PathBuf>, NiteError> {
        let has_data = |d: &Path| d.join(DATA_FILE).is_file();
        let cwd = std::env::current_dir().ok();
        if cwd.as_deref().is_some_and(has_data) {
            return Ok(None);
        }
        let lib_dir = self
            .path
            .as_ref()
            .and_then(|p| p.parent())
            .map(Path::to_path_buf);
        if let Some(dir) = lib_dir.as_deref().filter(|d| has_data(d)) {
            return Ok(Some(dir.to_path_buf()));
        }
        let looked: Vec<String> = cwd
            .iter()
            .chain(lib_dir.iter())
            .map(|d| d.join(DATA_FILE).display().to_string())
            .collect();
        Err(NiteError::DataMissing {
            looked: if looked.is_empty() {
                "the working directory (unknown)".into()
            } else {
                looked.join(", ")
            },
        })
    }

    /// Initializes NiTE2 (`niteInitialize`, which also initializes OpenNI2) for as long as
    /// the session lives.
    pub fn initialize(self: &Arc<Self>) -> Result<NiteSession, NiteError> {
        let mut sessions = self.sessions.lock().unwrap_or_else(|e| e.into_inner());
        if *sessions == 0 {
            // SAFETY: NiteCAPI.h: `NiteStatus niteInitialize();`.
            let status = self.in_data_dir(|| unsafe { (self.api.initialize)() })?;
            if status != NITE_STATUS_OK {
                return Err(call_error(
                    "niteInitialize",
                    status,
                    " (NiTE2 could not initialize OpenNI2; is libOpenNI2.so the one NiTE2 expects?)",
                ));
            }
        }
        *sessions += 1;
        Ok(NiteSession { lib: self.clone() })
    }
}

enum LoadError {
    Open(String),
    Nite(NiteError),
}

/// The path of a mapped shared object whose file name is `name` (Linux: /proc/self/maps).
fn mapped_path(name: &str) -> Option<PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    maps.lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .find(|p| Path::new(p).file_name().is_some_and(|f| f == name))
        .map(PathBuf::from)
}

impl NiteLibrary {
    /// Runs `f` in NiTE2's data folder ([`NiteLibrary::data_dir`]), restoring the working
    /// directory after. The folder is chosen and entered under one process-wide lock:
    /// choosing it outside would look at a working directory another thread has
    /// borrowed for a moment (two trackers starting at once then read each other's
    /// data).
    fn in_data_dir<T>(&self, f: impl FnOnce() -> T) -> Result<T, NiteError> {
        // The lock OpenNI2's initialization takes too: it changes directory as well.
        let _lock = openni::working_directory();
        let Some(dir) = self.data_dir()? else {
            return Ok(f());
        };
        let previous = std::env::current_dir().map_err(|e| NiteError::WorkingDirectory {
            dir: "(the current one)".into(),
            error: e.to_string(),
        })?;
        std::env::set_current_dir(&dir).map_err(|e| NiteError::WorkingDirectory {
            dir: dir.display().to_string(),
            error: e.to_string(),
        })?;
        struct Restore(PathBuf);
        impl Drop for Restore {
            fn drop(&mut self) {
                if let Err(e) = std::env::set_current_dir(&self.0) {
                    tracing::error!("cannot change back to {}: {e}", self.0.display());
                }
            }
        }
        let _restore = Restore(previous);
        Ok(f())
    }
}

/// NiTE2 initialized; `niteShutdown` when the last session is dropped.
pub struct NiteSession {
    lib: Arc<NiteLibrary>,
}

impl std::fmt::Debug for NiteSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("NiteSession")
    }
}

impl Drop for NiteSession {
    fn drop(&mut self) {
        let mut sessions = self.lib.sessions.lock().unwrap_or_else(|e| e.into_inner());
        *sessions = sessions.saturating_sub(1);
        if *sessions == 0 {
            // SAFETY: balances the niteInitialize of the first session; every tracker
            // made in these sessions has been shut down (trackers borrow their session).
            unsafe { (self.lib.api.shutdown)() };
        }
    }
}

/// Set by NiTE2's `readyForNextFrame` callback (from NiTE2's own thread), waited on by
/// the capture thread.
#[derive(Default)]
struct FrameSignal {
    ready: Mutex<u64>,
    changed: Condvar,
}

/// `OniGeneralCallback` given to `niteRegisterUserTrackerCallbacks`.
unsafe extern "C" fn on_ready_for_next_frame(cookie: *mut c_void) {
    if cookie.is_null() {
        return;
    }
    // SAFETY: the cookie is the `FrameSignal` owned by the `UserTracker`, which
    // unregisters this callback before the signal is dropped.
    let signal = unsafe { &*(cookie as *const FrameSignal) };
    let mut ready = signal.ready.lock().unwrap_or_else(|e| e.into_inner());
    *ready = ready.wrapping_add(1);
    signal.changed.notify_all();
}

/// A NiTE2 user tracker (`niteInitializeUserTracker*`), shut down on drop.
pub struct UserTracker {
    lib: Arc<NiteLibrary>,
    handle: NiteUserTrackerHandle,
    /// Registered with NiTE2 by address; boxed so that the address is stable.
    callbacks: Box<NiteUserTrackerCallbacks>,
    signal: Arc<FrameSignal>,
    /// The `ready` count already consumed.
    seen: u64,
}

// SAFETY: the handle is an opaque token NiTE2 accepts from any thread; the tracker is
// used through `&mut self` from one thread at a time. The callback side only touches
// `FrameSignal`, which is Sync.
unsafe impl Send for UserTracker {}

impl std::fmt::Debug for UserTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("UserTracker")
    }
}

impl UserTracker {
    /// Creates a user tracker on `device` (an open OpenNI2 device, through its C++
    /// `openni::Device` object), or on the first device NiTE2 finds when `None`.
    /// `cpp_device` must outlive the tracker. `smoothing` is NiTE's skeleton smoothing
    /// factor, 0 (none) ..1.
    pub fn create(
        session: &NiteSession,
        cpp_device: Option<&mut openni::CppDevice>,
        smoothing: f32,
    ) -> Result<UserTracker, NiteError> {
        let lib = session.lib.clone();
        let api = lib.api;
        let mut handle: NiteUserTrackerHandle = std::ptr::null_mut();
        let (call, status) = match cpp_device {
            Some(dev) => {
                let dev_ptr = dev.as_mut_ptr();
                // SAFETY: NiteCAPI.h: `niteInitializeUserTrackerByDevice(void* pDevice,
                // NiteUserTrackerHandle*)` with an `openni::Device*`; `dev` has that
                // class's layout (bindgen, from OpenNI.h) and outlives the tracker.
                let status = lib.in_data_dir(|| unsafe {
                    (api.initialize_user_tracker_by_device)(dev_ptr, &mut handle)
                })?;
                ("niteInitializeUserTrackerByDevice", status)
            }
            None => {
                // SAFETY: NiteCAPI.h: `niteInitializeUserTracker(NiteUserTrackerHandle*)`.
                let status =
                    lib.in_data_dir(|| unsafe { (api.initialize_user_tracker)(&mut handle) })?;
                ("niteInitializeUserTracker", status)
            }
        };
        if status != NITE_STATUS_OK || handle.is_null() {
            return Err(call_error(
                call,
                status,
                " (no depth stream: is the device plugged in, powered and not used by another program? \
                 NiTE2 also fails like this when its NiTE2/ data folder or NiTE.ini is unreadable)",
            ));
        }
        let signal = Arc::new(FrameSignal::default());
        let mut tracker = UserTracker {
            lib,
            handle,
            callbacks: Box::new(NiteUserTrackerCallbacks {
                ready_for_next_frame: Some(on_ready_for_next_frame),
            }),
            signal,
            seen: 0,
        };
        let cookie = Arc::as_ptr(&tracker.signal) as *mut c_void;
        // SAFETY: valid tracker; the callbacks struct and the cookie live in `tracker`
        // and are unregistered in Drop before they are freed.
        let status =
            unsafe { (api.register_callbacks)(tracker.handle, &mut *tracker.callbacks, cookie) };
        if status != NITE_STATUS_OK {
            tracker.callbacks.ready_for_next_frame = None;
            return Err(call_error("niteRegisterUserTrackerCallbacks", status, ""));
        }
        // SAFETY: valid tracker.
        let status =
            unsafe { (api.set_skeleton_smoothing)(tracker.handle, smoothing.clamp(0.0, 1.0)) };
        if status != NITE_STATUS_OK {
            tracing::warn!(
                "NiTE2 niteSetSkeletonSmoothing({smoothing}) failed: {}",
                status_name(status)
            );
        }
        Ok(tracker)
    }

    /// Waits up to `timeout` for NiTE2 to announce a new frame; true when one is ready.
    pub fn wait_ready(&mut self, timeout: Duration) -> bool {
        let ready = self.signal.ready.lock().unwrap_or_else(|e| e.into_inner());
        let (ready, _) = self
            .signal
            .changed
            .wait_timeout_while(ready, timeout, |r| *r == self.seen)
            .unwrap_or_else(|e| e.into_inner());
        if *ready != self.seen {
            self.seen = *ready;
            true
        } else {
            false
        }
    }

    /// Reads the newest frame (`niteReadUserTrackerFrame`); released when the returned
    /// guard is dropped.
    pub fn read_frame(&mut self) -> Result<TrackerFrame<'_>, NiteError> {
        let mut frame: *mut NiteUserTrackerFrame = std::ptr::null_mut();
        // SAFETY: valid tracker and out-pointer.
        let status = unsafe { (self.lib.api.read_frame)(self.handle, &mut frame) };
        if status != NITE_STATUS_OK {
            return Err(call_error("niteReadUserTrackerFrame", status, ""));
        }
        if frame.is_null() {
            return Err(NiteError::MalformedFrame(
                "niteReadUserTrackerFrame gave a null frame".into(),
            ));
        }
        let guard = TrackerFrame {
            tracker: self,
            frame,
        };
        let raw = guard.raw();
        if raw.user_count < 0
            || raw.user_count > MAX_USERS
            || (raw.user_count > 0 && raw.users.is_null())
        {
            return Err(NiteError::MalformedFrame(format!(
                "userCount {} with user array {:p} (expected 0..={MAX_USERS} users)",
                raw.user_count, raw.users
            )));
        }
        Ok(guard)
    }

    /// `niteStartSkeletonTracking` for a new user.
    pub fn start_skeleton_tracking(&self, user: NiteUserId) -> Result<(), NiteError> {
        // SAFETY: valid tracker.
        let status = unsafe { (self.lib.api.start_skeleton_tracking)(self.handle, user) };
        if status == NITE_STATUS_OK {
            Ok(())
        } else {
            Err(call_error("niteStartSkeletonTracking", status, ""))
        }
    }

    /// `niteStopSkeletonTracking`.
    pub fn stop_skeleton_tracking(&self, user: NiteUserId) {
        // SAFETY: valid tracker.
        unsafe { (self.lib.api.stop_skeleton_tracking)(self.handle, user) }
    }
}

/// More users than any NiTE2 frame holds (NiTE tracks up to 15, user ids are shorts):
/// anything above is a corrupt frame.
pub const MAX_USERS: i32 = 64;

impl Drop for UserTracker {
    fn drop(&mut self) {
        let api = self.lib.api;
        if self.callbacks.ready_for_next_frame.is_some() {
            // SAFETY: unregisters the struct registered in `create` (same address).
            unsafe { (api.unregister_callbacks)(self.handle, &mut *self.callbacks) };
        }
        // SAFETY: the handle came from niteInitializeUserTracker* and is shut down once;
        // no frame is outstanding (frames borrow the tracker mutably).
        let status = unsafe { (api.shutdown_user_tracker)(self.handle) };
        if status != NITE_STATUS_OK {
            tracing::warn!(
                "NiTE2 niteShutdownUserTracker failed: {}",
                status_name(status)
            );
        }
    }
}

/// A frame read from a [`UserTracker`], released (`niteUserTrackerFrameRelease`) on drop.
pub struct TrackerFrame<'a> {
    tracker: &'a mut UserTracker,
    frame: *mut NiteUserTrackerFrame,
}

impl TrackerFrame<'_> {
    fn raw(&self) -> &NiteUserTrackerFrame {
        // SAFETY: non-null frame from niteReadUserTrackerFrame, valid until released.
        unsafe { &*self.frame }
    }

    /// The depth frame's device timestamp, µs.
    pub fn timestamp_us(&self) -> u64 {
        self.raw().timestamp
    }

    /// NiTE's frame counter.
    pub fn frame_index(&self) -> i32 {
        self.raw().frame_index
    }

    /// The users in this frame.
    pub fn users(&self) -> &[NiteUserData] {
        let raw = self.raw();
        if raw.user_count <= 0 || raw.users.is_null() {
            return &[];
        }
        // SAFETY: checked in `read_frame`: 0 < userCount <= MAX_USERS and a non-null
        // array NiTE2 filled with that many NiteUserData, valid until release.
        unsafe { std::slice::from_raw_parts(raw.users, raw.user_count as usize) }
    }

    /// The tracker the frame came from (to start tracking a user seen in it).
    pub fn tracker(&self) -> &UserTracker {
        self.tracker
    }
}

impl Drop for TrackerFrame<'_> {
    fn drop(&mut self) {
        // SAFETY: releases the frame read in `read_frame`, exactly once.
        let status =
            unsafe { (self.tracker.lib.api.release_frame)(self.tracker.handle, self.frame) };
        if status != NITE_STATUS_OK {
            tracing::warn!(
                "NiTE2 niteUserTrackerFrameRelease failed: {}",
                status_name(status)
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_follow_config_then_environment_then_search_path() {
        let dir = tempfile::tempdir().unwrap();
        let c = candidates(dir.path().to_str().unwrap());
        assert_eq!(c, vec![dir.path().join(LIBRARY_NAME)]);
        let c = candidates("/opt/nite/libNiTE2.so");
        assert_eq!(c, vec![PathBuf::from("/opt/nite/libNiTE2.so")]);
        let c = candidates("");
        assert_eq!(c.last(), Some(&PathBuf::from(LIBRARY_NAME)));
    }

    #[test]
    fn a_missing_library_says_what_was_tried_and_how_to_install() {
        let dir = tempfile::tempdir().unwrap();
        let e = NiteLibrary::load(dir.path().to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&dir.path().join(LIBRARY_NAME).display().to_string()),
            "{e}"
        );
        assert!(
            e.contains("capture.nite2_path") && e.contains("NITE2_REDIST64"),
            "{e}"
        );
        assert!(e.contains("osc:7110"), "{e}");
    }

    #[test]
    fn status_names() {
        assert_eq!(
            status_name(NITE_STATUS_OUT_OF_FLOW),
            "NITE_STATUS_OUT_OF_FLOW"
        );
        assert_eq!(status_name(42), "unknown NiteStatus");
    }
}
