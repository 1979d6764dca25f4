//! The Kinect source itself, built with the `kinect` feature: OpenNI2 opens the device,
//! NiTE2 tracks the users, each of its frames becomes a moodcast frame.

use crate::capture::nite::{NiteError, NiteLibrary, NiteSession, UserTracker};
use crate::capture::nite_abi::*;
use crate::capture::openni::{self, OpenNi};
use crate::capture::{CaptureConfig, CaptureError, Source, push_event, state_of_confidence};
use crate::skeleton::{Body, Frame, Joint, NITE_JOINT_COUNT, Skeleton};
use glam::{DQuat, DVec3};
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Tuning of the Kinect source.
#[derive(Debug, Clone, PartialEq)]
pub struct KinectOptions {
    /// NiTE's skeleton smoothing factor, 0 (raw) ..1. Default 0: moodcast's own One Euro
    /// filter (`[filter]`) smooths after the style transfer, and smoothing before it would
    /// damp the very motion spectrum the style acts on.
    pub smoothing: f32,
    /// No frame from NiTE2 for this long means the device is gone.
    pub stall_timeout: Duration,
    /// This many failed reads in a row mean the tracker is gone.
    pub max_read_errors: u32,
    /// First wait before re-opening; doubles each failed attempt up to `backoff_max`.
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
}

impl Default for KinectOptions {
    fn default() -> KinectOptions {
        KinectOptions {
            smoothing: 0.0,
            stall_timeout: Duration::from_secs(2),
            max_read_errors: 3,
            backoff_initial: Duration::from_millis(250),
            backoff_max: Duration::from_secs(5),
        }
    }
}

/// What happened to a user or to the device.
#[derive(Debug, Clone, PartialEq)]
pub enum UserEvent {
    /// A user appeared (skeleton tracking was requested).
    New(u32),
    /// NiTE is calibrating the user's skeleton.
    Calibrating(u32),
    /// Calibration failed for a reason NiTE names (`not in pose`, `hands`, `head`, `legs`,
    /// `torso`); NiTE keeps trying.
    CalibrationFailed { user: u32, reason: &'static str },
    /// The user's skeleton is tracked: their joints are in the frames from now on.
    Tracked(u32),
    /// The skeleton is no longer tracked but the user is still seen.
    TrackingLost(u32),
    /// The user left (or the tracker was re-created); the id may be reused.
    Lost(u32),
    /// The device or tracker stopped answering; re-opening with back-off.
    DeviceLost { reason: String },
    /// The tracker is back after `attempts` tries.
    Reconnected { attempts: u32 },
}

/// Counters of the Kinect source (all since it was opened).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct KinectStats {
    /// Frames returned.
    pub frames: u64,
    pub users_new: u64,
    pub calibrations: u64,
    pub calibration_errors: u64,
    /// Skeletons that became tracked.
    pub skeletons_tracked: u64,
    pub skeletons_lost: u64,
    pub users_lost: u64,
    /// Failed `niteReadUserTrackerFrame` calls.
    pub read_errors: u64,
    /// Times the device or tracker was declared lost.
    pub device_losses: u64,
    /// Failed attempts to re-open.
    pub reopen_failures: u64,
    /// Successful re-opens.
    pub reconnects: u64,
}

/// Maps the device clock (µs) and frame counter onto session time and `seq`, monotonic
/// across device restarts: the clock is trusted between restarts; a restart (the clock
/// runs backwards or jumps more than 10 s) re-anchors at the wall-clock time elapsed.
#[derive(Debug)]
struct Timeline {
    anchor: Option<(u64, i64)>,
    last_ts: u64,
    last_time_us: i64,
    last_index: Option<i32>,
    last_seq: Option<u64>,
    last_wall: Option<Instant>,
}

const MAX_CLOCK_JUMP_US: u64 = 10_000_000;

impl Timeline {
    fn new() -> Timeline {
        Timeline {
            anchor: None,
            last_ts: 0,
            last_time_us: 0,
            last_index: None,
            last_seq: None,
            last_wall: None,
        }
    }

    /// The device restarted: the next frame re-anchors.
    fn restart(&mut self) {
        self.anchor = None;
        self.last_index = None;
    }

    fn map(&mut self, ts: u64, index: i32, now: Instant) -> (i64, u64) {
        let jumped = ts < self.last_ts || ts - self.last_ts > MAX_CLOCK_JUMP_US;
        let time = match self.anchor {
            Some((a_ts, a_time)) if !jumped && ts >= a_ts => a_time + (ts - a_ts) as i64,
            _ => {
                let t = match self.last_wall {
                    None => 0,
                    Some(w) => {
                        let dt = now.saturating_duration_since(w).as_micros() as i64;
                        self.last_time_us + dt.max(1)
                    }
                };
                self.anchor = Some((ts, t));
                t
            }
        };
        let time = if self.last_wall.is_some() && time <= self.last_time_us {
            self.last_time_us + 1
        } else {
            time
        };
        let seq = match (self.last_seq, self.last_index) {
            (None, _) => 0,
            (Some(s), Some(li)) if index > li && index - li <= 10_000 => s + (index - li) as u64,
            (Some(s), _) => s + 1,
        };
        self.last_ts = ts;
        self.last_time_us = time;
        self.last_index = Some(index);
        self.last_seq = Some(seq);
        self.last_wall = Some(now);
        (time, seq)
    }
}

/// One open NiTE2 tracker on one device. Fields drop in order: tracker, C++ device
/// object, OpenNI2 device, NiTE2 session.
struct Session {
    tracker: UserTracker,
    _cpp_device: Option<openni::CppDevice>,
    device: Option<openni::Device>,
    _nite: NiteSession,
}

/// A user NiTE2 has told us about.
#[derive(Debug, Clone, Copy)]
struct KnownUser {
    id: NiteUserId,
    skeleton: NiteSkeletonState,
}

/// The Kinect source (`--source kinect`).
pub struct KinectSource {
    nite: Arc<NiteLibrary>,
    openni: OpenNi,
    device_uri: String,
    options: KinectOptions,
    skeleton: Arc<Skeleton>,
    session: Option<Session>,
    users: Vec<KnownUser>,
    timeline: Timeline,
    stats: KinectStats,
    events: VecDeque<UserEvent>,
    last_frame: Instant,
    consecutive_read_errors: u32,
    /// Failed re-open attempts since the device was lost.
    attempts: u32,
    next_attempt: Option<Instant>,
    description: String,
}

impl std::fmt::Debug for KinectSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KinectSource")
            .field("description", &self.description)
            .field("stats", &self.stats)
            .finish()
    }
}

impl KinectSource {
    /// Loads NiTE2 (`capture.nite2_path`, `NITE2_REDIST64`, search path), initializes
    /// OpenNI2, opens `capture.device_uri` (or checks that some device is there) and
    /// starts a user tracker. Every failure here says what is missing and how to get it.
    pub fn open(config: &CaptureConfig) -> Result<KinectSource, CaptureError> {
        Self::open_with(config, KinectOptions::default())
    }

    /// [`KinectSource::open`] with explicit tuning.
    pub fn open_with(
        config: &CaptureConfig,
        options: KinectOptions,
    ) -> Result<KinectSource, CaptureError> {
        let nite = NiteLibrary::load(&config.nite2_path)
            .map_err(|e| CaptureError::Device(e.to_string()))?;
        let openni = OpenNi::initialize().map_err(|e| CaptureError::Device(e.to_string()))?;
        let mut source = KinectSource {
            description: String::new(),
            nite,
            openni,
            device_uri: config.device_uri.trim().to_string(),
            options,
            skeleton: Arc::new(Skeleton::nite2()),
            session: None,
            users: Vec::new(),
            timeline: Timeline::new(),
            stats: KinectStats::default(),
            events: VecDeque::new(),
            last_frame: Instant::now(),
            consecutive_read_errors: 0,
            attempts: 0,
            next_attempt: None,
        };
        let session = source.open_session().map_err(CaptureError::Device)?;
        source.description = source.describe_session(&session);
        source.session = Some(session);
        source.last_frame = Instant::now();
        tracing::info!("kinect: {}", source.description);
        Ok(source)
    }

    /// Counters since the source was opened.
    pub fn stats(&self) -> KinectStats {
        self.stats
    }

    /// The user and device events since the last call, oldest first (at most 256 are
    /// kept).
    pub fn drain_events(&mut self) -> impl Iterator<Item = UserEvent> + '_ {
        self.events.drain(..)
    }

    /// True while a tracker is open (false while re-opening after a loss).
    pub fn is_connected(&self) -> bool {
        self.session.is_some()
    }

    fn describe_session(&self, session: &Session) -> String {
        let lib = match self.nite.path() {
            Some(p) => format!("NiTE2 {} ({})", self.nite.version(), p.display()),
            None => format!("NiTE2 {}", self.nite.version()),
        };
        match &session.device {
            Some(d) => {
                let i = d.info();
                format!(
                    "kinect: {lib}, OpenNI2 {}, device {} ({} {})",
                    self.openni.version(),
                    i.uri,
                    i.vendor,
                    i.name
                )
            }
            None => format!(
                "kinect: {lib}, OpenNI2 {}, first device",
                self.openni.version()
            ),
        }
    }

    fn open_session(&self) -> Result<Session, String> {
        let nite = self.nite.initialize().map_err(|e| e.to_string())?;
        let (device, mut cpp_device) = if self.device_uri.is_empty() {
            match self.openni.devices() {
                Ok(list) if list.is_empty() => {
                    return Err(openni::OpenNiError::NoDevice.to_string());
                }
                Ok(_) => (None, None),
                Err(e) => return Err(e.to_string()),
            }
        } else {
            let device = self
                .openni
                .open(&self.device_uri)
                .map_err(|e| e.to_string())?;
            let cpp = device.cpp_device();
            (Some(device), Some(cpp))
        };
        let tracker = UserTracker::create(&nite, cpp_device.as_mut(), self.options.smoothing)
            .map_err(|e: NiteError| e.to_string())?;
        Ok(Session {
            tracker,
            _cpp_device: cpp_device,
            device,
            _nite: nite,
        })
    }

    /// Drops the session, reports why, releases every user and schedules a re-open.
    fn lose_session(&mut self, reason: String) {
        self.session = None;
        self.stats.device_losses += 1;
        tracing::warn!("kinect: device or tracker lost: {reason}; re-opening with back-off");
        push_event(&mut self.events, UserEvent::DeviceLost { reason });
        for user in std::mem::take(&mut self.users) {
            if user.skeleton == NITE_SKELETON_TRACKED {
                self.stats.skeletons_lost += 1;
            }
            self.stats.users_lost += 1;
            push_event(&mut self.events, UserEvent::Lost(user.id as u32));
        }
        self.timeline.restart();
        self.consecutive_read_errors = 0;
        self.attempts = 0;
        self.next_attempt = Some(Instant::now() + self.options.backoff_initial);
    }

    fn backoff(&self) -> Duration {
        let factor = 1u32.checked_shl(self.attempts.min(16)).unwrap_or(u32::MAX);
        self.options
            .backoff_initial
            .saturating_mul(factor)
            .min(self.options.backoff_max)
    }

    /// One re-open attempt when it is due.
    fn try_reopen(&mut self) {
        let due = self.next_attempt.is_none_or(|t| Instant::now() >= t);
        if !due {
            return;
        }
        match self.open_session() {
            Ok(session) => {
                let attempts = self.attempts + 1;
                tracing::info!(
                    "kinect: tracker re-opened after {attempts} attempt(s): {}",
                    self.describe_session(&session)
                );
                self.session = Some(session);
                self.stats.reconnects += 1;
                push_event(&mut self.events, UserEvent::Reconnected { attempts });
                self.attempts = 0;
                self.next_attempt = None;
                self.last_frame = Instant::now();
            }
            Err(e) => {
                self.attempts += 1;
                self.stats.reopen_failures += 1;
                let wait = self.backoff();
                tracing::warn!(
                    "kinect: re-open attempt {} failed, next in {:.2} s: {e}",
                    self.attempts,
                    wait.as_secs_f64()
                );
                self.next_attempt = Some(Instant::now() + wait);
            }
        }
    }

    fn read_failed(&mut self, e: NiteError) {
        self.stats.read_errors += 1;
        self.consecutive_read_errors += 1;
        tracing::warn!("kinect: {e} ({} in a row)", self.consecutive_read_errors);
        if self.consecutive_read_errors >= self.options.max_read_errors {
            let n = self.consecutive_read_errors;
            self.lose_session(format!("{n} failed reads in a row, the last: {e}"));
        }
    }

    /// Reads the announced frame into `out` (false: the read failed).
    fn read(&mut self, out: &mut Frame) -> bool {
        match self.read_into(out) {
            Ok(()) => true,
            Err(e) => {
                self.read_failed(e);
                false
            }
        }
    }

    /// Fills `out` from NiTE2's newest frame, reusing its buffers.
    fn read_into(&mut self, out: &mut Frame) -> Result<(), NiteError> {
        let now = Instant::now();
        let Some(session) = self.session.as_mut() else {
            return Err(NiteError::MalformedFrame("no tracker open".into()));
        };
        let frame = session.tracker.read_frame()?;
        self.consecutive_read_errors = 0;
        let (time_us, seq) = self
            .timeline
            .map(frame.timestamp_us(), frame.frame_index(), now);
        let mut used = 0;
        let mut events: [Option<UserEvent>; 8] = Default::default();
        for user in frame.users() {
            let (n, new) = update_user(&mut self.users, &mut self.stats, user, &mut events);
            // New to us, not only NITE_USER_STATE_NEW: the frame that carried the flag
            // may have been missed (a failed read, a re-created tracker).
            if new && let Err(e) = frame.tracker().start_skeleton_tracking(user.id) {
                tracing::warn!("kinect: user {}: {e}", user.id);
            }
            for e in events.iter_mut().take(n) {
                if let Some(e) = e.take() {
                    log_event(&e);
                    push_event(&mut self.events, e);
                }
            }
            if user.state & NITE_USER_STATE_LOST == 0
                && user.skeleton.state == NITE_SKELETON_TRACKED
            {
                if used == out.bodies.len() {
                    out.bodies.push(Body::default());
                }
                fill_body(&mut out.bodies[used], user);
                used += 1;
            }
        }
        drop(frame);
        out.bodies.truncate(used);
        out.time_us = time_us;
        out.seq = seq;
        out.captured = None;
        out.style = Default::default();
        self.last_frame = now;
        self.stats.frames += 1;
        Ok(())
    }
}

fn log_event(e: &UserEvent) {
    match e {
        UserEvent::New(u) => {
            tracing::info!("kinect: user {u} new, skeleton tracking requested")
        }
        UserEvent::Calibrating(u) => tracing::info!("kinect: user {u} calibrating"),
        UserEvent::CalibrationFailed { user, reason } => {
            tracing::info!("kinect: user {user} calibration failed ({reason}), NiTE2 retries")
        }
        UserEvent::Tracked(u) => tracing::info!("kinect: user {u} tracked"),
        UserEvent::TrackingLost(u) => tracing::info!("kinect: user {u} skeleton tracking lost"),
        UserEvent::Lost(u) => tracing::info!("kinect: user {u} lost"),
        UserEvent::DeviceLost { reason } => tracing::warn!("kinect: device lost: {reason}"),
        UserEvent::Reconnected { attempts } => {
            tracing::info!("kinect: reconnected after {attempts} attempt(s)")
        }
    }
}

fn calibration_error_name(state: NiteSkeletonState) -> Option<&'static str> {
    match state {
        NITE_SKELETON_CALIBRATION_ERROR_NOT_IN_POSE => Some("not in pose"),
        NITE_SKELETON_CALIBRATION_ERROR_HANDS => Some("hands"),
        NITE_SKELETON_CALIBRATION_ERROR_HEAD => Some("head"),
        NITE_SKELETON_CALIBRATION_ERROR_LEGS => Some("legs"),
        NITE_SKELETON_CALIBRATION_ERROR_TORSO => Some("torso"),
        _ => None,
    }
}

/// Applies one user's state in a frame to the known users; writes the resulting events
/// into `out` and returns how many, and whether the user is new to us.
fn update_user(
    users: &mut Vec<KnownUser>,
    stats: &mut KinectStats,
    user: &NiteUserData,
    out: &mut [Option<UserEvent>; 8],
) -> (usize, bool) {
    let id = user.id as u32;
    let mut n = 0;
    let mut emit = |e: UserEvent| {
        if n < out.len() {
            out[n] = Some(e);
            n += 1;
        }
    };
    let mut new = false;
    let index = match users.iter().position(|u| u.id == user.id) {
        Some(i) => i,
        None => {
            if user.state & NITE_USER_STATE_LOST != 0 {
                // Lost before we ever saw it: nothing to release.
                return (0, false);
            }
            new = true;
            stats.users_new += 1;
            emit(UserEvent::New(id));
            users.push(KnownUser {
                id: user.id,
                skeleton: NITE_SKELETON_NONE,
            });
            users.len() - 1
        }
    };
    let before = users[index].skeleton;
    let now = user.skeleton.state;
    if now != before {
        if before == NITE_SKELETON_TRACKED {
            stats.skeletons_lost += 1;
            emit(UserEvent::TrackingLost(id));
        }
        match now {
            NITE_SKELETON_CALIBRATING => {
                stats.calibrations += 1;
                emit(UserEvent::Calibrating(id));
            }
            NITE_SKELETON_TRACKED => {
                stats.skeletons_tracked += 1;
                emit(UserEvent::Tracked(id));
            }
            s => {
                if let Some(reason) = calibration_error_name(s) {
                    stats.calibration_errors += 1;
                    emit(UserEvent::CalibrationFailed { user: id, reason });
                }
            }
        }
        users[index].skeleton = now;
    }
    if user.state & NITE_USER_STATE_LOST != 0 {
        if users[index].skeleton == NITE_SKELETON_TRACKED {
            stats.skeletons_lost += 1;
        }
        stats.users_lost += 1;
        emit(UserEvent::Lost(id));
        users.swap_remove(index);
    }
    (n, new)
}

/// One tracked NiTE user as a body of the NiTE2 skeleton (metres, confidence kept),
/// written into `body` (its joint buffer is reused).
fn fill_body(body: &mut Body, user: &NiteUserData) {
    body.id = user.id as u32;
    body.joints.clear();
    body.joints.resize(NITE_JOINT_COUNT, Joint::default());
    for (i, raw) in user.skeleton.joints.iter().enumerate() {
        let slot = usize::try_from(raw.joint_type)
            .ok()
            .filter(|&t| t < NITE_JOINT_COUNT)
            .unwrap_or(i);
        body.joints[slot] = joint_from_nite(raw);
    }
}

/// NiTE joint (mm, confidences) -> moodcast joint (m).
fn joint_from_nite(raw: &NiteSkeletonJoint) -> Joint {
    let p = raw.position;
    let position = DVec3::new(p.x as f64, p.y as f64, p.z as f64) * 1e-3;
    // A position that is not finite has no confidence (and so is not tracked).
    let confidence = if raw.position_confidence.is_finite() && position.is_finite() {
        raw.position_confidence.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = raw.orientation;
    let quat = DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64);
    let orientation = (raw.orientation_confidence > 0.0 && quat.is_finite() && quat.length() > 0.5)
        .then(|| quat.normalize());
    Joint {
        position,
        orientation,
        confidence,
        state: state_of_confidence(confidence),
    }
}

/// How long one wait for NiTE2 lasts before the stop flag is checked again.
const POLL: Duration = Duration::from_millis(50);

impl Source for KinectSource {
    fn skeleton(&self) -> Arc<Skeleton> {
        self.skeleton.clone()
    }

    fn nominal_rate_hz(&self) -> f64 {
        30.0
    }

    fn describe(&self) -> String {
        self.description.clone()
    }

    fn next_frame_into(
        &mut self,
        stop: &AtomicBool,
        frame: &mut Frame,
    ) -> Result<bool, CaptureError> {
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(false);
            }
            let Some(session) = self.session.as_mut() else {
                self.try_reopen();
                if self.session.is_none() {
                    let wait = self
                        .next_attempt
                        .map(|t| t.saturating_duration_since(Instant::now()))
                        .unwrap_or(POLL)
                        .min(POLL);
                    std::thread::sleep(wait);
                }
                continue;
            };
            if session.tracker.wait_ready(POLL) {
                if self.read(frame) {
                    return Ok(true);
                }
            } else if self.last_frame.elapsed() >= self.options.stall_timeout {
                let secs = self.last_frame.elapsed().as_secs_f64();
                self.lose_session(format!("no frame from NiTE2 for {secs:.1} s (unplugged?)"));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::TrackingState;

    fn user(id: i16, state: i32, skeleton: NiteSkeletonState) -> NiteUserData {
        let mut u = NiteUserData {
            id,
            state,
            ..Default::default()
        };
        u.skeleton.state = skeleton;
        u
    }

    #[test]
    fn user_lifecycle_events_and_counts() {
        let mut users = Vec::new();
        let mut stats = KinectStats::default();
        let mut out: [Option<UserEvent>; 8] = Default::default();
        let mut run = |u: NiteUserData, users: &mut Vec<KnownUser>, stats: &mut KinectStats| {
            let (n, _) = update_user(users, stats, &u, &mut out);
            out.iter_mut()
                .take(n)
                .filter_map(Option::take)
                .collect::<Vec<_>>()
        };
        let vis = NITE_USER_STATE_VISIBLE;
        assert_eq!(
            run(
                user(3, vis | NITE_USER_STATE_NEW, NITE_SKELETON_NONE),
                &mut users,
                &mut stats
            ),
            vec![UserEvent::New(3)]
        );
        assert_eq!(
            run(
                user(3, vis, NITE_SKELETON_CALIBRATING),
                &mut users,
                &mut stats
            ),
            vec![UserEvent::Calibrating(3)]
        );
        assert_eq!(
            run(
                user(3, vis, NITE_SKELETON_CALIBRATION_ERROR_HANDS),
                &mut users,
                &mut stats
            ),
            vec![UserEvent::CalibrationFailed {
                user: 3,
                reason: "hands"
            }]
        );
        assert_eq!(
            run(user(3, vis, NITE_SKELETON_TRACKED), &mut users, &mut stats),
            vec![UserEvent::Tracked(3)]
        );
        assert!(run(user(3, vis, NITE_SKELETON_TRACKED), &mut users, &mut stats).is_empty());
        assert_eq!(
            run(
                user(3, NITE_USER_STATE_LOST, NITE_SKELETON_NONE),
                &mut users,
                &mut stats
            ),
            vec![UserEvent::TrackingLost(3), UserEvent::Lost(3)]
        );
        assert!(users.is_empty());
        assert_eq!(stats.users_new, 1);
        assert_eq!(stats.calibration_errors, 1);
        assert_eq!(stats.skeletons_tracked, 1);
        assert_eq!(stats.skeletons_lost, 1);
        assert_eq!(stats.users_lost, 1);
    }

    #[test]
    fn joints_become_metres_with_confidence_and_state() {
        let raw = NiteSkeletonJoint {
            joint_type: 0,
            position: NitePoint3f {
                x: 120.0,
                y: -450.5,
                z: 2100.0,
            },
            position_confidence: 1.0,
            orientation: NiteQuaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 2.0,
            },
            orientation_confidence: 0.5,
        };
        let j = joint_from_nite(&raw);
        assert!((j.position - DVec3::new(0.12, -0.4505, 2.1)).length() < 1e-9);
        assert_eq!(j.state, TrackingState::Tracked);
        assert_eq!(j.orientation, Some(DQuat::IDENTITY));
        let half = joint_from_nite(&NiteSkeletonJoint {
            position_confidence: 0.5,
            orientation_confidence: 0.0,
            ..raw
        });
        assert_eq!(half.state, TrackingState::Inferred);
        assert_eq!(half.orientation, None);
        let bad = joint_from_nite(&NiteSkeletonJoint {
            position: NitePoint3f {
                x: f32::NAN,
                y: 0.0,
                z: 0.0,
            },
            position_confidence: f32::NAN,
            ..raw
        });
        assert_eq!(bad.state, TrackingState::NotTracked);
        assert_eq!(bad.confidence, 0.0);
    }

    #[test]
    fn bodies_place_joints_by_their_type() {
        let mut u = user(1, NITE_USER_STATE_VISIBLE, NITE_SKELETON_TRACKED);
        for (i, j) in u.skeleton.joints.iter_mut().enumerate() {
            // Reversed order in the array; the type says where each belongs.
            j.joint_type = (NITE_JOINT_COUNT - 1 - i) as i32;
            j.position.x = j.joint_type as f32 * 1000.0;
            j.position_confidence = 1.0;
        }
        let mut b = Body::default();
        fill_body(&mut b, &u);
        for (i, j) in b.joints.iter().enumerate() {
            assert_eq!(j.position.x, i as f64);
        }
    }

    #[test]
    fn timeline_follows_the_device_clock_and_stays_monotonic_across_restarts() {
        let mut t = Timeline::new();
        let t0 = Instant::now();
        assert_eq!(t.map(5_000_000, 100, t0), (0, 0));
        assert_eq!(
            t.map(5_033_333, 101, t0 + Duration::from_millis(33)),
            (33_333, 1)
        );
        // A dropped frame: the counter skips one.
        assert_eq!(
            t.map(5_100_000, 103, t0 + Duration::from_millis(100)),
            (100_000, 3)
        );
        // Device restarted: clock and counter start over; time continues from the wall clock.
        t.restart();
        let (time, seq) = t.map(0, 0, t0 + Duration::from_millis(600));
        assert_eq!(seq, 4);
        assert!((time - 600_000).abs() < 1_000, "{time}");
        let (time2, seq2) = t.map(33_333, 1, t0 + Duration::from_millis(633));
        assert_eq!((time2 - time, seq2), (33_333, 5));
        // A clock that runs backwards without a restart still gives increasing times.
        let (time3, _) = t.map(10, 2, t0 + Duration::from_millis(634));
        assert!(time3 > time2);
    }
}
