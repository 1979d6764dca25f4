//! The `osc:PORT` source: skeletons from other trackers' OSC output, so that a Kinect
//! for Windows SDK, Nuitrack or OpenNI1 setup elsewhere can feed moodcast.
//!
//! Understood (UDP, bound to `capture.osc_bind`, 127.0.0.1 unless configured):
//! - OSCeleton: `/joint s name, i user, f x, f y, f z [, f confidence]`, and `/new_user i`,
//!   `/new_skel i`, `/lost_user i`. Names are OSCeleton's (`head`, `neck`, `torso`,
//!   `l_shoulder`, `r_hand`, `l_foot`, ... plus OpenNI1's `waist`, `l_wrist`,
//!   `l_fingertip`, `l_ankle`). Coordinates are OSCeleton's normalised ones
//!   (x = (1280 − X)/2560, y = (960 − Y)/1920, z = Z·7.8125/10000 with X, Y, Z in mm) or,
//!   from `-r`/`-xr` (raw) builds, millimetres; a message with |z| > 20 is taken as
//!   millimetres (a normalised z never exceeds 7.8125 × 10 m). Without a confidence
//!   argument a joint has confidence 1 (OSCeleton only sends joints with confidence ≥ 0.5).
//! - KinectV2-OSC: `/bodies/{trackingId}/joints/{JointType} f x, f y, f z [, s state]`
//!   (Kinect v2 camera space, metres; state `Tracked`, `Inferred` or `NotTracked`).
//!   `/bodies/{id}/hands/{Left|Right} s state [s confidence]` goes to
//!   [`Source::report_hands_to`] (ignored without it).
//!
//! Every frame is in the Kinect v2 skeleton. OSCeleton's joints map as NiTE's do
//! ([`crate::skeleton::NiteJoint::kinect`]); joints a sender did not send are filled in
//! so that every position is finite: SpineBase at the midpoint of the hips, any other
//! joint at its nearest received ancestor (both `NotTracked`, confidence 0: the live
//! style stage makes its own stand-ins from tracked joints, `style::live::derive`).
//! The two protocols have separate body ids: OSCeleton users keep their number
//! (0..2^31; a negative user is malformed), KinectV2-OSC tracking ids (64-bit) are folded
//! to 31 bits with the top bit set (2^31..2^32), so `/joint head 1` and `/bodies/1/...`
//! are two bodies. Coordinates must be floats or doubles: int and int64 arguments are
//! malformed there (no sender writes them; a stray `/joint sihhh` is not a position).
//!
//! Grouping messages into frames (senders send one message per joint, OSCeleton one
//! bundle per user per frame): the frame being assembled is closed
//! 1. when a joint arrives that it already has (the sender has started its next frame),
//! 2. when, after a datagram, it holds every (body, joint) the previous frame held (the
//!    usual case: no added latency), or
//! 3. after [`QUIET`] without a joint message (a body appeared, or left, or the sender
//!    stopped).
//!
//! Under load (stray datagrams, a flood from another program):
//! - rule 1 never closes a frame less than half a frame period (`capture.osc_rate_hz`)
//!   after the previous one: a joint that repeats sooner replaces the value instead, so
//!   stray datagrams cannot split frames (rule 2, a frame that holds everything the
//!   previous one held, still closes at once: a sender faster than the configured rate
//!   keeps every frame);
//! - a body with fewer than [`MIN_BODY_JOINTS`] joints in a frame is a fragment, not a
//!   body: it is left out of the frame (counted in [`OscStats::fragments`]) and out of
//!   the bodies the next frame is expected to cover;
//! - when [`MAX_BODIES`] bodies are pending, a new body takes the slot of a pending one
//!   that was not in the previous frame and has fewer joints, so a flood of made-up
//!   bodies cannot crowd out the real one;
//! - silence runs on the clock: from [`IDLE_AFTER`] after the last frame with bodies on,
//!   while that frame's bodies are not known lost, an empty frame is returned every frame period (for at
//!   most [`IDLE_TICKS_FOR`]), so that the pipeline's body timeout releases a body whose
//!   sender went quiet, and the sinks announce it lost.
//!
//! The frame time is when its first message arrived (µs since the source was bound).
//! Packets that do not decode, and known messages with the wrong arguments or non-finite
//! numbers, are dropped and counted ([`OscStats::malformed`]); unknown addresses are
//! counted as ignored. Nothing a sender does can make the source fail.

mod parse;
pub use parse::kinect_v2_osc_body_id;
pub(crate) use parse::number;
use parse::{Parsed, parse_kinect_v2_osc, parse_osceleton_joint};

use super::{CaptureConfig, CaptureError, Source, push_event};
use crate::skeleton::{
    Body, Frame, Joint, KINECT_JOINT_COUNT, KinectJoint, Skeleton, TrackingState,
};
use glam::DVec3;
use rosc::{OscMessage, OscPacket, OscType};
use std::collections::VecDeque;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A frame being assembled is closed after this long without a joint message.
pub const QUIET: Duration = Duration::from_millis(10);

/// How long one socket wait lasts when nothing is pending (the stop flag is checked in
/// between).
const POLL: Duration = Duration::from_millis(50);

/// At most this many bodies per frame (more are dropped and counted as malformed).
pub const MAX_BODIES: usize = 16;

/// Fewest joints a body must have in a frame to be in it (fewer: a fragment).
pub const MIN_BODY_JOINTS: u32 = 3;

/// Silence after which empty frames are returned at the frame rate.
pub const IDLE_AFTER: Duration = Duration::from_millis(250);

/// How long after the last frame with bodies empty frames are returned.
pub const IDLE_TICKS_FOR: Duration = Duration::from_secs(30);

/// Deepest bundle nesting accepted, bundles (a bundle inside a bundle is depth 2). The
/// check ([`nesting_ok`]) runs before decoding: `rosc` decodes nested bundles by
/// recursion, so a datagram of thousands of nested bundles would exhaust its stack.
pub const MAX_BUNDLE_DEPTH: usize = 8;

/// Socket receive buffer asked for, bytes (the kernel may cap it at `net.core.rmem_max`):
/// a burst of datagrams waits there rather than being dropped by the kernel.
const RECEIVE_BUFFER_BYTES: usize = 4 << 20;

/// Asks for a larger receive buffer; best effort (a smaller one only drops sooner).
fn set_receive_buffer(socket: &UdpSocket, bytes: usize) {
    #[cfg(unix)]
    {
        use std::os::fd::AsRawFd;
        let size = bytes as libc::c_int;
        // SAFETY: a valid socket descriptor and a pointer to a c_int of the given length.
        let r = unsafe {
            libc::setsockopt(
                socket.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_RCVBUF,
                (&size as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        if r != 0 {
            tracing::debug!(
                "osc: cannot enlarge the receive buffer: {}",
                std::io::Error::last_os_error()
            );
        }
    }
}

/// Completed frames waiting to be taken; the oldest is dropped (and counted) beyond this.
const READY_FRAMES: usize = 8;

/// Counters of the OSC source.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OscStats {
    /// UDP datagrams received.
    pub datagrams: u64,
    /// OSC messages decoded (inside bundles too).
    pub messages: u64,
    /// Joint messages used.
    pub joints: u64,
    /// Frames returned.
    pub frames: u64,
    /// Datagrams that did not decode and messages with wrong arguments: dropped.
    pub malformed: u64,
    /// Messages with an address this source does not use, or an unknown joint name.
    pub ignored: u64,
    /// Completed frames dropped because nobody took them in time.
    pub dropped_frames: u64,
    /// Socket errors other than time-outs.
    pub socket_errors: u64,
    /// Bodies left out of a frame for having fewer than [`MIN_BODY_JOINTS`] joints.
    pub fragments: u64,
    /// Empty frames returned while the sender was silent.
    pub idle_frames: u64,
}

/// A user event announced by an OSCeleton-style sender.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OscEvent {
    /// `/new_user i`
    NewUser(u32),
    /// `/new_skel i`
    NewSkeleton(u32),
    /// `/lost_user i`
    LostUser(u32),
}

/// One body of the frame being assembled.
#[derive(Debug, Clone)]
struct PendingBody {
    id: u32,
    joints: [Joint; KINECT_JOINT_COUNT],
    /// Bit `i`: joint `i` has arrived.
    received: u32,
}

/// The `osc:PORT` source.
pub struct OscSource {
    socket: UdpSocket,
    local: SocketAddr,
    skeleton: Arc<Skeleton>,
    started: Instant,
    buf: Vec<u8>,
    pending: Vec<PendingBody>,
    pending_len: usize,
    pending_started: Option<Instant>,
    last_joint_at: Option<Instant>,
    /// (body, received mask) of the last closed frame.
    expected: Vec<(u32, u32)>,
    ready: VecDeque<Frame>,
    spare: Vec<Frame>,
    seq: u64,
    stats: OscStats,
    events: VecDeque<OscEvent>,
    /// `capture.osc_rate_hz`.
    rate_hz: f64,
    /// Half a frame period: the shortest time between two frames.
    min_frame: Duration,
    /// When the last frame was closed.
    last_close: Option<Instant>,
    /// When the last frame with bodies was closed.
    last_bodies: Option<Instant>,
    /// Where KinectV2-OSC's hand states go (`Source::report_hands_to`).
    hands: Option<Arc<crate::post::fingers::SourceHands>>,
    /// When the next empty frame is due while silent.
    next_idle: Option<Instant>,
    /// [`OscSource::stats`] as published for the pipeline's summary.
    published: Arc<super::SourceCounters>,
}

impl std::fmt::Debug for OscSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OscSource")
            .field("local", &self.local)
            .field("stats", &self.stats)
            .finish()
    }
}

impl OscSource {
    /// Listens on `capture.osc_bind`:`port` (port 0: any free port, see
    /// [`OscSource::local_addr`]).
    pub fn bind(port: u16, config: &CaptureConfig) -> Result<OscSource, CaptureError> {
        let ip: std::net::IpAddr = config.osc_bind.parse().map_err(|_| {
            CaptureError::Config(format!(
                "capture.osc_bind: found {:?}, expected an IP address such as 127.0.0.1",
                config.osc_bind
            ))
        })?;
        let addr = SocketAddr::new(ip, port);
        let socket = UdpSocket::bind(addr).map_err(|e| {
            CaptureError::Device(format!(
                "cannot listen for OSC on {addr}: {e} (another program on that port? pick another with osc:PORT)"
            ))
        })?;
        let local = socket
            .local_addr()
            .map_err(|e| CaptureError::Device(format!("OSC socket on {addr}: {e}")))?;
        set_receive_buffer(&socket, RECEIVE_BUFFER_BYTES);
        tracing::info!("osc: listening on {local} (OSCeleton /joint, KinectV2-OSC /bodies/...)");
        Ok(OscSource {
            socket,
            local,
            skeleton: Skeleton::kinect_v2_arc(),
            started: Instant::now(),
            buf: vec![0; 65_536],
            pending: Vec::new(),
            pending_len: 0,
            pending_started: None,
            last_joint_at: None,
            expected: Vec::new(),
            ready: VecDeque::with_capacity(READY_FRAMES),
            spare: Vec::new(),
            seq: 0,
            stats: OscStats::default(),
            events: VecDeque::new(),
            rate_hz: config.osc_rate_hz,
            min_frame: Duration::from_secs_f64(0.5 / config.osc_rate_hz.clamp(1.0, 1000.0)),
            last_close: None,
            last_bodies: None,
            hands: None,
            next_idle: None,
            published: Arc::default(),
        })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Counters since the source was bound.
    pub fn stats(&self) -> OscStats {
        self.stats
    }

    /// Copies the counters into [`OscSource::published`].
    fn publish(&self) {
        use std::sync::atomic::Ordering::Relaxed;
        let (p, s) = (&self.published, &self.stats);
        p.malformed.store(s.malformed, Relaxed);
        p.ignored.store(s.ignored, Relaxed);
        p.fragments.store(s.fragments, Relaxed);
        p.idle_frames.store(s.idle_frames, Relaxed);
        p.dropped_frames.store(s.dropped_frames, Relaxed);
        p.socket_errors.store(s.socket_errors, Relaxed);
    }

    /// The user events since the last call, oldest first.
    pub fn drain_events(&mut self) -> impl Iterator<Item = OscEvent> + '_ {
        self.events.drain(..)
    }

    /// Handles `bytes` as if they had arrived as one datagram now (for fuzzing and tests:
    /// the same path as the socket's). Datagrams longer than the receive buffer (64 KiB)
    /// are cut to it, as the socket would.
    pub fn handle_bytes(&mut self, bytes: &[u8]) {
        let len = bytes.len().min(self.buf.len());
        self.buf[..len].copy_from_slice(&bytes[..len]);
        self.handle_datagram(len, Instant::now());
    }

    /// Completed frames waiting to be taken (for fuzzing and tests).
    pub fn ready_frames(&self) -> usize {
        self.ready.len()
    }

    /// Decodes one datagram received at `now` and assembles frames from it.
    fn handle_datagram(&mut self, len: usize, now: Instant) {
        self.stats.datagrams += 1;
        if !nesting_ok(&self.buf[..len]) {
            self.stats.malformed += 1;
            return;
        }
        let packet = match rosc::decoder::decode_udp(&self.buf[..len]) {
            // One datagram is one packet: bytes left over mean a bundle element ran past
            // the end (rosc stops there and keeps what it read).
            Ok(([], p)) => p,
            _ => {
                self.stats.malformed += 1;
                return;
            }
        };
        self.handle_packet(packet, now, 0);
        if self.pending_len > 0 && self.covers_expected() {
            self.close_pending();
        }
    }

    /// Whether a frame may be closed at `now`: half a frame period after the last one.
    fn may_close(&self, now: Instant) -> bool {
        self.last_close
            .is_none_or(|t| now.saturating_duration_since(t) >= self.min_frame)
    }

    fn handle_packet(&mut self, packet: OscPacket, now: Instant, depth: usize) {
        match packet {
            OscPacket::Message(m) => {
                self.stats.messages += 1;
                self.handle_message(m, now);
            }
            OscPacket::Bundle(b) => {
                // Unreachable after `nesting_ok`; kept so that this recursion is bounded
                // on its own.
                if depth >= MAX_BUNDLE_DEPTH {
                    self.stats.malformed += 1;
                    return;
                }
                for p in b.content {
                    self.handle_packet(p, now, depth + 1);
                }
            }
        }
    }

    fn handle_message(&mut self, m: OscMessage, now: Instant) {
        let addr = m.addr.as_str();
        match addr {
            "/joint" => match parse_osceleton_joint(&m.args) {
                Parsed::Joint { body, joint, value } => self.add_joint(body, joint, value, now),
                Parsed::Ignored | Parsed::Hand { .. } => self.stats.ignored += 1,
                Parsed::Malformed => self.stats.malformed += 1,
            },
            "/new_user" | "/new_skel" | "/lost_user" => match m.args.as_slice() {
                [OscType::Int(id)] => {
                    let id = *id as u32;
                    let event = match addr {
                        "/new_user" => OscEvent::NewUser(id),
                        "/new_skel" => OscEvent::NewSkeleton(id),
                        _ => {
                            self.forget_body(id);
                            OscEvent::LostUser(id)
                        }
                    };
                    push_event(&mut self.events, event);
                }
                _ => self.stats.malformed += 1,
            },
            _ if addr.starts_with("/bodies/") => match parse_kinect_v2_osc(addr, &m.args) {
                Parsed::Joint { body, joint, value } => self.add_joint(body, joint, value, now),
                Parsed::Hand { body, side, state } => match &self.hands {
                    Some(h) => h.report(body, side, state),
                    None => self.stats.ignored += 1,
                },
                Parsed::Ignored => self.stats.ignored += 1,
                Parsed::Malformed => self.stats.malformed += 1,
            },
            _ => self.stats.ignored += 1,
        }
    }

    /// A user left: it is no longer expected, and what arrived of it is dropped.
    fn forget_body(&mut self, id: u32) {
        self.expected.retain(|(b, _)| *b != id);
        if let Some(i) = self.pending[..self.pending_len]
            .iter()
            .position(|b| b.id == id)
        {
            self.pending[i..self.pending_len].rotate_left(1);
            self.pending_len -= 1;
        }
    }

    fn add_joint(&mut self, body: u32, joint: KinectJoint, value: Joint, now: Instant) {
        let bit = 1u32 << joint.index();
        let index = match self.pending[..self.pending_len]
            .iter()
            .position(|b| b.id == body)
        {
            Some(i) => {
                if self.pending[i].received & bit == 0 || !self.may_close(now) {
                    // A repeat sooner than half a frame after the last frame replaces
                    // the value: stray datagrams do not split frames.
                    i
                } else {
                    // Rule 1: the sender has moved on to its next frame.
                    self.close_pending();
                    self.start_body(body)
                }
            }
            None => self.start_body(body),
        };
        if index >= MAX_BODIES {
            self.stats.malformed += 1;
            return;
        }
        if self.pending_started.is_none() {
            self.pending_started = Some(now);
        }
        let b = &mut self.pending[index];
        b.joints[joint.index()] = value;
        b.received |= bit;
        self.last_joint_at = Some(now);
        self.stats.joints += 1;
    }

    /// Adds an empty body to the pending frame and returns its index (MAX_BODIES when the
    /// frame is full).
    fn start_body(&mut self, id: u32) -> usize {
        if self.pending_len >= MAX_BODIES {
            // Full: a body of the previous frame takes the slot of the pending body with
            // the fewest joints that was not in it; a body that was not either only
            // takes the slot of such a body that is still a fragment.
            let newcomer_expected = self.expected.iter().any(|(b, _)| *b == id);
            let victim = self.pending[..self.pending_len]
                .iter()
                .enumerate()
                .filter(|(_, b)| !self.expected.iter().any(|(e, _)| *e == b.id))
                .filter(|(_, b)| newcomer_expected || b.received.count_ones() < MIN_BODY_JOINTS)
                .min_by_key(|(_, b)| b.received.count_ones())
                .map(|(i, _)| i);
            let Some(v) = victim else {
                return MAX_BODIES;
            };
            self.stats.fragments += 1;
            let b = &mut self.pending[v];
            b.id = id;
            b.received = 0;
            return v;
        }
        if self.pending_len == self.pending.len() {
            self.pending.push(PendingBody {
                id,
                joints: [Joint::default(); KINECT_JOINT_COUNT],
                received: 0,
            });
        } else {
            let b = &mut self.pending[self.pending_len];
            b.id = id;
            b.received = 0;
        }
        self.pending_len += 1;
        self.pending_len - 1
    }

    /// Rule 2: the pending frame holds everything the previous frame held.
    fn covers_expected(&self) -> bool {
        !self.expected.is_empty()
            && self.expected.iter().all(|(id, mask)| {
                self.pending[..self.pending_len]
                    .iter()
                    .any(|b| b.id == *id && b.received & mask == *mask)
            })
    }

    /// Turns the pending bodies into a ready frame (fragments left out; no frame when
    /// nothing but fragments was pending).
    fn close_pending(&mut self) {
        if self.pending_len == 0 {
            return;
        }
        let now = Instant::now();
        let started = self.pending_started.take().unwrap_or(now);
        let whole = self.pending[..self.pending_len]
            .iter()
            .filter(|b| b.received.count_ones() >= MIN_BODY_JOINTS)
            .count();
        self.stats.fragments += (self.pending_len - whole) as u64;
        if whole == 0 {
            self.pending_len = 0;
            return;
        }
        self.last_close = Some(now);
        self.last_bodies = Some(now);
        self.next_idle = None;
        let mut frame = self.spare.pop().unwrap_or_default();
        frame.time_us = started.saturating_duration_since(self.started).as_micros() as i64;
        frame.seq = self.seq;
        self.seq += 1;
        frame.captured = None;
        frame.style = Default::default();
        frame.bodies.resize_with(whole, Body::default);
        self.expected.clear();
        for (pending, body) in self.pending[..self.pending_len]
            .iter()
            .filter(|b| b.received.count_ones() >= MIN_BODY_JOINTS)
            .zip(frame.bodies.iter_mut())
        {
            body.id = pending.id;
            body.joints.clear();
            body.joints.extend_from_slice(&pending.joints);
            fill_missing(&mut body.joints, pending.received);
            self.expected.push((pending.id, pending.received));
        }
        self.pending_len = 0;
        self.push_ready(frame);
    }

    /// An empty frame at `now` while the sender is silent.
    fn idle_frame(&mut self, now: Instant) {
        let mut frame = self.spare.pop().unwrap_or_default();
        frame.time_us = now.saturating_duration_since(self.started).as_micros() as i64;
        frame.seq = self.seq;
        self.seq += 1;
        frame.captured = None;
        frame.style = Default::default();
        frame.bodies.clear();
        self.last_close = Some(now);
        self.stats.idle_frames += 1;
        self.push_ready(frame);
    }

    /// When the next empty frame is due (None: no ticking now).
    fn idle_due(&mut self) -> Option<Instant> {
        if self.pending_len > 0 || self.expected.is_empty() {
            return None;
        }
        let last_bodies = self.last_bodies?;
        if last_bodies.elapsed() > IDLE_TICKS_FOR {
            return None;
        }
        Some(*self.next_idle.get_or_insert(last_bodies + IDLE_AFTER))
    }

    fn push_ready(&mut self, frame: Frame) {
        if self.ready.len() >= READY_FRAMES
            && let Some(old) = self.ready.pop_front()
        {
            self.stats.dropped_frames += 1;
            self.spare.push(old);
        }
        self.ready.push_back(frame);
    }
}

/// Gives every joint not in `received` a finite position: SpineBase at the middle of the
/// hips, others at their nearest received ancestor, else at the mean of the
/// received joints (not tracked, confidence 0).
fn fill_missing(joints: &mut [Joint], received: u32) {
    let has = |k: KinectJoint| received & (1 << k.index()) != 0;
    let mut mean = DVec3::ZERO;
    let mut n = 0.0;
    for k in KinectJoint::ALL {
        if has(k) {
            mean += joints[k.index()].position;
            n += 1.0;
        }
    }
    let mean = if n > 0.0 { mean / n } else { DVec3::ZERO };
    for k in KinectJoint::ALL {
        if has(k) {
            continue;
        }
        if k == KinectJoint::SpineBase && has(KinectJoint::HipLeft) && has(KinectJoint::HipRight) {
            let p = (joints[KinectJoint::HipLeft.index()].position
                + joints[KinectJoint::HipRight.index()].position)
                * 0.5;
            joints[k.index()] = Joint {
                position: p,
                orientation: None,
                confidence: 0.0,
                state: TrackingState::NotTracked,
            };
            continue;
        }
        let mut at = mean;
        let mut cur = k.parent();
        while let Some(p) = cur {
            if has(p) {
                at = joints[p.index()].position;
                break;
            }
            cur = p.parent();
        }
        joints[k.index()] = Joint {
            position: at,
            orientation: None,
            confidence: 0.0,
            state: TrackingState::NotTracked,
        };
    }
}

impl Source for OscSource {
    fn skeleton(&self) -> Arc<Skeleton> {
        self.skeleton.clone()
    }

    fn nominal_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn describe(&self) -> String {
        format!("osc:{} on {}", self.local.port(), self.local.ip())
    }

    fn counters(&self) -> Option<Arc<super::SourceCounters>> {
        Some(self.published.clone())
    }

    fn report_hands_to(&mut self, hands: Arc<crate::post::fingers::SourceHands>) {
        self.hands = Some(hands);
    }

    fn next_frame_into(
        &mut self,
        stop: &AtomicBool,
        frame: &mut Frame,
    ) -> Result<bool, CaptureError> {
        loop {
            if let Some(mut ready) = self.ready.pop_front() {
                std::mem::swap(frame, &mut ready);
                self.spare.push(ready);
                self.stats.frames += 1;
                self.publish();
                return Ok(true);
            }
            if stop.load(Ordering::Relaxed) {
                self.publish();
                return Ok(false);
            }
            let wait = match self.last_joint_at {
                Some(t) if self.pending_len > 0 => {
                    let since_close = self.last_close.map_or(self.min_frame, |c| c.elapsed());
                    let left = QUIET
                        .saturating_sub(t.elapsed())
                        .max(self.min_frame.saturating_sub(since_close));
                    if left.is_zero() {
                        // Rule 3.
                        self.close_pending();
                        continue;
                    }
                    left.max(Duration::from_millis(1))
                }
                _ => match self.idle_due() {
                    Some(due) => {
                        let now = Instant::now();
                        if now >= due {
                            self.idle_frame(now);
                            self.next_idle = Some(
                                due + Duration::from_secs_f64(
                                    1.0 / self.rate_hz.clamp(1.0, 1000.0),
                                ),
                            );
                            continue;
                        }
                        (due - now).clamp(Duration::from_millis(1), POLL)
                    }
                    None => POLL,
                },
            };
            // A zero timeout would block forever; `wait` is at least 1 ms.
            if let Err(e) = self.socket.set_read_timeout(Some(wait)) {
                self.stats.socket_errors += 1;
                tracing::warn!("osc: cannot set the socket time-out: {e}");
                std::thread::sleep(wait);
                continue;
            }
            match self.socket.recv_from(&mut self.buf) {
                Ok((len, _from)) => self.handle_datagram(len, Instant::now()),
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) =>
                {
                    self.publish()
                }
                Err(e) => {
                    // E.g. ICMP errors surfaced on the socket: not fatal for a listener.
                    self.stats.socket_errors += 1;
                    tracing::debug!("osc: receive error on {}: {e}", self.local);
                }
            }
        }
    }
}

/// True when no bundle in `bytes` is nested deeper than [`MAX_BUNDLE_DEPTH`]. Walks the
/// OSC bundle structure (`#bundle\0`, an 8-byte timetag, then big-endian `u32` size +
/// element pairs) with one cursor per open bundle: no recursion and no allocation. An
/// element whose size runs past its bundle ends the walk of that bundle (the decoder
/// then rejects the datagram).
pub fn nesting_ok(bytes: &[u8]) -> bool {
    const TAG: &[u8] = b"#bundle\0";
    const HEADER: usize = 16;
    if !bytes.starts_with(TAG) {
        return true;
    }
    // (next element, end) of each open bundle, outermost first.
    let mut open = [(0usize, 0usize); MAX_BUNDLE_DEPTH];
    open[0] = (HEADER, bytes.len());
    let mut depth = 1;
    while depth > 0 {
        let (pos, end) = open[depth - 1];
        let Some(size) = bytes
            .get(pos..pos + 4)
            .filter(|_| pos + 4 <= end)
            .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize)
        else {
            depth -= 1;
            continue;
        };
        let Some(element_end) = (pos + 4).checked_add(size).filter(|e| *e <= end) else {
            depth -= 1;
            continue;
        };
        open[depth - 1].0 = element_end;
        if bytes[pos + 4..element_end].starts_with(TAG) {
            if depth >= MAX_BUNDLE_DEPTH {
                return false;
            }
            open[depth] = (pos + 4 + HEADER, element_end);
            depth += 1;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn s(v: &str) -> OscType {
        OscType::String(v.into())
    }

    #[test]
    fn osceleton_normalised_and_raw_coordinates_become_metres() {
        // Normalised: x = (1280 - X)/2560 etc. for X = 200 mm, Y = -300 mm, Z = 2000 mm.
        let (x, y, z) = (
            (1280.0 - 200.0) / 2560.0,
            (960.0 - -300.0) / 1920.0,
            2000.0 * 7.8125 / 10000.0,
        );
        let Parsed::Joint { body, joint, value } = parse_osceleton_joint(&[
            s("l_hand"),
            OscType::Int(2),
            OscType::Float(x as f32),
            OscType::Float(y as f32),
            OscType::Float(z as f32),
        ]) else {
            panic!("not a joint");
        };
        assert_eq!((body, joint), (2, KinectJoint::HandLeft));
        assert!(
            (value.position - DVec3::new(0.2, -0.3, 2.0)).length() < 1e-5,
            "{:?}",
            value.position
        );
        assert_eq!(value.state, TrackingState::Tracked);
        let Parsed::Joint { value, .. } = parse_osceleton_joint(&[
            s("torso"),
            OscType::Int(1),
            OscType::Float(200.0),
            OscType::Float(-300.0),
            OscType::Float(2000.0),
            OscType::Float(0.5),
        ]) else {
            panic!("not a joint");
        };
        assert!((value.position - DVec3::new(0.2, -0.3, 2.0)).length() < 1e-9);
        assert_eq!(
            (value.confidence, value.state),
            (0.5, TrackingState::Inferred)
        );
    }

    #[test]
    fn bad_osceleton_messages_are_malformed_unknown_joints_ignored() {
        let xyz = [
            OscType::Float(0.5),
            OscType::Float(0.5),
            OscType::Float(1.0),
        ];
        let mut args = vec![s("l_collar"), OscType::Int(1)];
        args.extend(xyz.iter().cloned());
        assert_eq!(parse_osceleton_joint(&args), Parsed::Ignored);
        assert_eq!(
            parse_osceleton_joint(&[s("head"), OscType::Int(1)]),
            Parsed::Malformed
        );
        assert_eq!(
            parse_osceleton_joint(&[
                s("head"),
                OscType::Int(1),
                OscType::Float(f32::NAN),
                OscType::Float(0.0),
                OscType::Float(1.0)
            ]),
            Parsed::Malformed
        );
        assert_eq!(
            parse_osceleton_joint(&[
                s("head"),
                s("1"),
                OscType::Float(0.0),
                OscType::Float(0.0),
                OscType::Float(1.0)
            ]),
            Parsed::Malformed
        );
    }

    #[test]
    fn kinect_v2_osc_addresses() {
        let args = [
            OscType::Float(0.1),
            OscType::Float(0.2),
            OscType::Float(2.5),
            s("Inferred"),
        ];
        let Parsed::Joint { body, joint, value } =
            parse_kinect_v2_osc("/bodies/72057594037928123/joints/ElbowLeft", &args)
        else {
            panic!("not a joint")
        };
        let id: u64 = 72057594037928123;
        assert_eq!(body, ((id ^ (id >> 32)) as u32 & 0x7fff_ffff) | 0x8000_0000);
        assert_eq!(joint, KinectJoint::ElbowLeft);
        assert_eq!(
            (value.state, value.confidence),
            (TrackingState::Inferred, 0.5)
        );
        assert!((value.position - DVec3::new(0.1, 0.2, 2.5)).length() < 1e-6);
        assert_eq!(
            parse_kinect_v2_osc("/bodies/1/hands/Left", &[s("Closed"), s("High")]),
            Parsed::Hand {
                body: kinect_v2_osc_body_id(1),
                side: 0,
                state: crate::post::fingers::HandState::Closed
            }
        );
        assert_eq!(
            parse_kinect_v2_osc("/bodies/1/hands/Right", &[s("Open"), s("Low")]),
            Parsed::Ignored
        );
        assert_eq!(
            parse_kinect_v2_osc("/bodies/x/joints/Head", &args),
            Parsed::Malformed
        );
        assert_eq!(
            parse_kinect_v2_osc("/bodies/1/joints/Head/extra", &args),
            Parsed::Malformed
        );
        assert_eq!(
            parse_kinect_v2_osc("/bodies/1/joints/Tail", &args),
            Parsed::Ignored
        );
        assert_eq!(
            parse_kinect_v2_osc("/bodies/1/joints/Head", &args[..2]),
            Parsed::Malformed
        );
        assert_eq!(
            parse_kinect_v2_osc(
                "/bodies/1/joints/Head",
                &[
                    OscType::Float(0.0),
                    OscType::Float(0.0),
                    OscType::Float(1.0),
                    s("Maybe")
                ]
            ),
            Parsed::Malformed
        );
    }

    #[test]
    fn missing_joints_get_finite_positions_from_what_arrived() {
        let mut joints = [Joint::default(); KINECT_JOINT_COUNT];
        let mut received = 0;
        for (k, p) in [
            (KinectJoint::HipLeft, DVec3::new(-0.1, 0.9, 2.0)),
            (KinectJoint::HipRight, DVec3::new(0.1, 0.9, 2.0)),
            (KinectJoint::SpineMid, DVec3::new(0.0, 1.2, 2.0)),
            (KinectJoint::ElbowLeft, DVec3::new(-0.3, 1.2, 2.0)),
        ] {
            joints[k.index()] = Joint::tracked(p);
            received |= 1 << k.index();
        }
        fill_missing(&mut joints, received);
        let spine_base = joints[KinectJoint::SpineBase.index()];
        // Not sent: not tracked, at the middle of the hips (the stage makes its own).
        assert_eq!(spine_base.state, TrackingState::NotTracked);
        assert!((spine_base.position - DVec3::new(0.0, 0.9, 2.0)).length() < 1e-12);
        let wrist = joints[KinectJoint::WristLeft.index()];
        assert_eq!(
            (wrist.state, wrist.confidence),
            (TrackingState::NotTracked, 0.0)
        );
        assert_eq!(wrist.position, DVec3::new(-0.3, 1.2, 2.0));
        assert!(joints.iter().all(|j| j.position.is_finite()));
    }

    fn source() -> OscSource {
        OscSource::bind(0, &CaptureConfig::default()).unwrap()
    }

    fn joint_msg(name: &str, user: i32, x: f32) -> OscPacket {
        OscPacket::Message(OscMessage {
            addr: "/joint".into(),
            args: vec![
                s(name),
                OscType::Int(user),
                OscType::Float(x),
                OscType::Float(0.5),
                OscType::Float(1.0),
            ],
        })
    }

    #[test]
    fn frames_close_on_repeat_then_on_covering_the_previous_frame() {
        let mut src = source();
        let t = Instant::now();
        for (i, name) in ["head", "neck", "torso"].iter().enumerate() {
            src.handle_packet(joint_msg(name, 1, i as f32 * 0.1), t, 0);
        }
        assert!(src.ready.is_empty());
        // `head` again: the first frame is complete (rule 1).
        src.handle_packet(joint_msg("head", 1, 0.5), t, 0);
        assert_eq!(src.ready.len(), 1);
        assert_eq!(src.expected, vec![(1, 0b1 << 3 | 0b1 << 2 | 0b1 << 1)]);
        src.handle_packet(joint_msg("neck", 1, 0.5), t, 0);
        src.handle_packet(joint_msg("torso", 1, 0.5), t, 0);
        // Every joint of the previous frame is there (rule 2, checked per datagram).
        assert!(src.covers_expected());
        src.close_pending();
        assert_eq!(src.ready.len(), 2);
        let f = &src.ready[0];
        assert_eq!(f.bodies.len(), 1);
        assert_eq!(f.bodies[0].joints.len(), KINECT_JOINT_COUNT);
        assert_eq!((src.ready[0].seq, src.ready[1].seq), (0, 1));
    }

    #[test]
    fn lost_users_are_no_longer_expected() {
        let mut src = source();
        let t = Instant::now();
        for user in [1, 2] {
            for name in ["head", "neck", "torso"] {
                src.handle_packet(joint_msg(name, user, 0.1), t, 0);
            }
        }
        src.close_pending();
        assert_eq!(src.expected.len(), 2);
        src.handle_packet(
            OscPacket::Message(OscMessage {
                addr: "/lost_user".into(),
                args: vec![OscType::Int(2)],
            }),
            t,
            0,
        );
        assert_eq!(src.expected.len(), 1);
        assert_eq!(
            src.drain_events().collect::<Vec<_>>(),
            vec![OscEvent::LostUser(2)]
        );
        for name in ["head", "neck", "torso"] {
            src.handle_packet(joint_msg(name, 1, 0.2), t, 0);
        }
        assert!(src.covers_expected());
    }

    #[test]
    fn stray_joints_neither_split_frames_nor_become_bodies() {
        let mut src = source();
        let t = Instant::now();
        let names = ["head", "neck", "torso", "l_shoulder", "r_shoulder"];
        for name in names {
            src.handle_packet(joint_msg(name, 1, 0.1), t, 0);
        }
        src.close_pending();
        assert_eq!(src.ready.len(), 1);
        // Right after that frame: a stray repeat of body 1's head and a one-joint body 7.
        src.handle_packet(joint_msg("head", 1, 9.0), t, 0);
        src.handle_packet(joint_msg("head", 7, 9.0), t, 0);
        // The real next frame, sooner than half a period after the last: head repeats
        // again, which replaces the value rather than closing a frame of one joint.
        for name in names {
            src.handle_packet(joint_msg(name, 1, 0.2), t, 0);
        }
        assert_eq!(src.ready.len(), 1);
        assert!(src.covers_expected());
        src.close_pending();
        assert_eq!(src.ready.len(), 2);
        let f = &src.ready[1];
        assert_eq!(f.bodies.len(), 1, "body 7 is a fragment");
        assert_eq!(f.bodies[0].id, 1);
        assert_eq!(src.stats.fragments, 1);
        assert_eq!(src.expected.len(), 1);
    }

    #[test]
    fn a_full_frame_of_made_up_bodies_does_not_crowd_out_the_real_one() {
        let mut src = source();
        let t = Instant::now();
        let names = ["head", "neck", "torso", "l_shoulder"];
        for name in names {
            src.handle_packet(joint_msg(name, 1, 0.1), t, 0);
        }
        src.close_pending();
        // 16 made-up bodies first, then the real one.
        for user in 100..100 + MAX_BODIES as i32 {
            src.handle_packet(joint_msg("head", user, 0.1), t, 0);
        }
        for name in names {
            src.handle_packet(joint_msg(name, 1, 0.2), t, 0);
        }
        src.close_pending();
        let f = src.ready.back().unwrap();
        assert_eq!(f.bodies.iter().map(|b| b.id).collect::<Vec<_>>(), vec![1]);
    }

    #[test]
    fn int_coordinates_are_malformed_and_the_protocols_have_their_own_ids() {
        let args = vec![
            s("head"),
            OscType::Int(1),
            OscType::Long(1),
            OscType::Long(2),
            OscType::Long(3),
        ];
        assert_eq!(parse_osceleton_joint(&args), Parsed::Malformed);
        let args = vec![
            s("head"),
            OscType::Int(-1),
            OscType::Float(0.5),
            OscType::Float(0.5),
            OscType::Float(1.0),
        ];
        assert_eq!(parse_osceleton_joint(&args), Parsed::Malformed);
        let Parsed::Joint { body, .. } = parse_kinect_v2_osc(
            "/bodies/1/joints/Head",
            &[
                OscType::Float(0.0),
                OscType::Float(0.0),
                OscType::Float(2.0),
            ],
        ) else {
            panic!()
        };
        assert_eq!(body, 0x8000_0001);
        assert_eq!(
            parse_kinect_v2_osc(
                "/bodies/1/joints/Head",
                &[OscType::Int(0), OscType::Int(0), OscType::Int(2)]
            ),
            Parsed::Malformed
        );
    }

    /// `inner` wrapped in `levels` bundles.
    fn nested(inner: Vec<u8>, levels: usize) -> Vec<u8> {
        let mut bytes = inner;
        for _ in 0..levels {
            let mut b = b"#bundle\0".to_vec();
            b.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0, 1]);
            b.extend_from_slice(&(bytes.len() as u32).to_be_bytes());
            b.extend_from_slice(&bytes);
            bytes = b;
        }
        bytes
    }

    #[test]
    fn deeply_nested_bundles_are_counted_malformed_before_decoding() {
        let joint = rosc::encoder::encode(&joint_msg("head", 1, 0.1)).unwrap();
        // 3,000 levels would overflow rosc's recursive decoder: refused unread.
        let deep = nested(joint.clone(), 3000);
        assert!(!nesting_ok(&deep));
        let mut src = source();
        src.buf[..deep.len()].copy_from_slice(&deep);
        src.handle_datagram(deep.len(), Instant::now());
        assert_eq!((src.stats.malformed, src.stats.messages), (1, 0));
        // The deepest accepted nesting still decodes; one more level does not.
        let ok = nested(joint.clone(), MAX_BUNDLE_DEPTH);
        assert!(nesting_ok(&ok));
        assert!(!nesting_ok(&nested(joint.clone(), MAX_BUNDLE_DEPTH + 1)));
        src.buf[..ok.len()].copy_from_slice(&ok);
        src.handle_datagram(ok.len(), Instant::now());
        assert_eq!((src.stats.malformed, src.stats.messages), (1, 1));
        // Sizes that run past the end stop the walk (the decoder rejects them).
        let mut cut = nested(joint, 2);
        cut.truncate(cut.len() - 3);
        assert!(nesting_ok(&cut));
        assert!(nesting_ok(b"#bundle\0"));
        assert!(nesting_ok(b""));
    }

    proptest! {
        #[test]
        fn any_bytes_are_handled_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
            let mut src = source();
            src.buf[..bytes.len()].copy_from_slice(&bytes);
            src.handle_datagram(bytes.len(), Instant::now());
            prop_assert_eq!(src.stats.datagrams, 1);
        }

        #[test]
        fn any_joint_arguments_are_handled_without_panic(
            name in "[a-z_]{0,12}", user in any::<i32>(), x in any::<f32>(), y in any::<f32>(), z in any::<f32>()
        ) {
            let parsed = parse_osceleton_joint(&[OscType::String(name), OscType::Int(user), OscType::Float(x), OscType::Float(y), OscType::Float(z)]);
            if let Parsed::Joint { value, .. } = parsed {
                prop_assert!(value.position.is_finite());
            }
        }
    }
}
