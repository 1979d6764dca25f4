//! moodcast recordings (`.mcr`): JSON Lines, append-only, flushed after every frame, so a
//! crash loses at most the frame being written.
//!
//! Line 1 is the header:
//! ```json
//! {"format":"moodcast-recording","version":1,
//!  "skeleton":{"kind":"kinect-v2","name":"kinect-v2",
//!              "joints":[{"name":"SpineBase","parent":null,"kinect":"SpineBase"}, ...]},
//!  "rate_hz":30.0,"units":"m","source":"kinect","start_unix_us":1718000000000000}
//! ```
//! (`start_unix_us` is `null` when the start is unknown, e.g. for a converted file.)
//! Every later line is one frame:
//! ```json
//! {"time_us":33333,"seq":1,"style":{"emotion":"angry","intensity":1.0},
//!  "bodies":[{"id":0,"positions":[[x,y,z], ...],"confidences":[1.0, ...],
//!             "states":[2, ...],"orientations":[[x,y,z,w] or null, ...]}]}
//! ```
//! Positions are world metres, one per skeleton joint; states are Kinect's (0 not
//! tracked, 1 inferred, 2 tracked); `orientations` is left out when no joint has one.
//! Numbers are written as the shortest decimal that reads back to the same `f64` (`f32`
//! values go through `f64` exactly), so a round trip is exact; a non-finite number is
//! written `null` and reads back as NaN.
//!
//! A file cut off anywhere (a crash mid-line) replays every complete frame before the cut,
//! and the cut is reported in [`ReadReport::warnings`] with its byte offset and line.

use super::{FormatError, ReadReport};
use crate::skeleton::{
    Body, CaptureStamp, Clip, Frame, Joint, JointInfo, KinectJoint, Skeleton, SkeletonKind,
    StyleTag, TrackingState,
};
use glam::{DQuat, DVec3};
use serde::ser::SerializeStruct;
use serde::{Deserialize, Serialize, Serializer};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

/// The `format` value of a recording header.
pub const FORMAT_NAME: &str = "moodcast-recording";

/// The recording format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// What a recording says about itself (its first line).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingHeader {
    /// The joint set of every body of every frame.
    pub skeleton: Arc<Skeleton>,
    /// Nominal frame rate, Hz.
    pub rate_hz: f64,
    /// Where the frames came from ("kinect", "osc:7110", a file path).
    pub source: String,
    /// Wall-clock start of the session, microseconds since the Unix epoch, when known.
    pub start_unix_us: Option<u64>,
}

impl RecordingHeader {
    /// A header for a session starting now.
    pub fn new(skeleton: Arc<Skeleton>, rate_hz: f64, source: impl Into<String>) -> Self {
        RecordingHeader {
            skeleton,
            rate_hz,
            source: source.into(),
            start_unix_us: Some(CaptureStamp::now().unix_us),
        }
    }

    /// A header for writing `clip` out (start time unknown).
    pub fn for_clip(clip: &Clip) -> Self {
        RecordingHeader {
            skeleton: clip.skeleton.clone(),
            rate_hz: clip.rate_hz,
            source: clip.source.clone(),
            start_unix_us: None,
        }
    }
}

// ---- header JSON ----

#[derive(Serialize, Deserialize)]
struct HeaderJoint {
    name: String,
    parent: Option<usize>,
    kinect: Option<String>,
}

#[derive(Serialize, Deserialize)]
struct HeaderSkeleton {
    kind: SkeletonKind,
    name: String,
    joints: Vec<HeaderJoint>,
}

#[derive(Serialize, Deserialize)]
struct HeaderLine {
    format: String,
    version: u32,
    skeleton: HeaderSkeleton,
    rate_hz: Option<f64>,
    units: String,
    source: String,
    start_unix_us: Option<u64>,
}

impl HeaderLine {
    fn of(h: &RecordingHeader) -> HeaderLine {
        HeaderLine {
            format: FORMAT_NAME.to_string(),
            version: FORMAT_VERSION,
            skeleton: HeaderSkeleton {
                kind: h.skeleton.kind(),
                name: h.skeleton.name().to_string(),
                joints: h
                    .skeleton
                    .joints()
                    .iter()
                    .map(|j| HeaderJoint {
                        name: j.name.clone(),
                        parent: j.parent,
                        kinect: j.kinect.map(|k| k.name().to_string()),
                    })
                    .collect(),
            },
            rate_hz: Some(h.rate_hz),
            units: "m".to_string(),
            source: h.source.clone(),
            start_unix_us: h.start_unix_us,
        }
    }

    fn into_header(self, label: &str) -> Result<RecordingHeader, FormatError> {
        let err = |m: String| FormatError::parse(label, 1, m);
        if self.format != FORMAT_NAME {
            return Err(err(format!(
                "format is '{}', expected '{FORMAT_NAME}'",
                self.format.escape_debug()
            )));
        }
        if self.version != FORMAT_VERSION {
            return Err(err(format!(
                "recording format version {}, but this moodcast reads version {FORMAT_VERSION}",
                self.version
            )));
        }
        if self.units != "m" {
            return Err(err(format!(
                "units are '{}', expected \"m\" (metres)",
                self.units.escape_debug()
            )));
        }
        let rate_hz = match self.rate_hz {
            Some(r) if r.is_finite() && r > 0.0 && r <= super::MAX_RATE_HZ => r,
            other => {
                return Err(err(format!(
                    "rate_hz is {}, expected a positive frame rate in Hz, at most {}",
                    other.map_or("null".to_string(), super::number_text),
                    super::MAX_RATE_HZ
                )));
            }
        };
        let mut joints = Vec::with_capacity(self.skeleton.joints.len());
        for j in self.skeleton.joints {
            let kinect = match j.kinect {
                None => None,
                Some(k) => Some(KinectJoint::from_name(&k).ok_or_else(|| {
                    err(format!(
                        "joint '{}' maps to '{}', which is not a Kinect v2 joint",
                        j.name.escape_debug(),
                        k.escape_debug()
                    ))
                })?),
            };
            joints.push(JointInfo {
                name: j.name,
                parent: j.parent,
                kinect,
            });
        }
        let skeleton = Skeleton::new(self.skeleton.kind, self.skeleton.name, joints)
            .map_err(|e| err(format!("skeleton: {e}")))?;
        Ok(RecordingHeader {
            skeleton: Arc::new(skeleton),
            rate_hz,
            source: self.source,
            start_unix_us: self.start_unix_us,
        })
    }
}

// ---- frame JSON, written without allocating ----

struct FrameOut<'a>(&'a Frame);
struct Bodies<'a>(&'a [Body]);
struct BodyOut<'a>(&'a Body);
struct StyleOut<'a>(&'a StyleTag);
/// A JSON array of one value per joint (`F` picks it), written without allocating.
struct PerJoint<'a, F>(&'a [Joint], F);

impl Serialize for FrameOut<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Frame", 4)?;
        st.serialize_field("time_us", &self.0.time_us)?;
        st.serialize_field("seq", &self.0.seq)?;
        st.serialize_field("style", &StyleOut(&self.0.style))?;
        st.serialize_field("bodies", &Bodies(&self.0.bodies))?;
        st.end()
    }
}

impl Serialize for StyleOut<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Style", 2)?;
        st.serialize_field("emotion", &self.0.emotion.as_deref())?;
        st.serialize_field("intensity", &f64::from(self.0.intensity))?;
        st.end()
    }
}

impl Serialize for Bodies<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(BodyOut))
    }
}

impl Serialize for BodyOut<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let joints = &self.0.joints;
        let with_orientations = joints.iter().any(|j| j.orientation.is_some());
        let mut st = s.serialize_struct("Body", if with_orientations { 5 } else { 4 })?;
        st.serialize_field("id", &self.0.id)?;
        st.serialize_field(
            "positions",
            &PerJoint(joints, |j: &Joint| j.position.to_array()),
        )?;
        st.serialize_field(
            "confidences",
            &PerJoint(joints, |j: &Joint| f64::from(j.confidence)),
        )?;
        st.serialize_field("states", &PerJoint(joints, |j: &Joint| j.state.to_kinect()))?;
        if with_orientations {
            st.serialize_field(
                "orientations",
                &PerJoint(joints, |j: &Joint| j.orientation.map(|q| q.to_array())),
            )?;
        }
        st.end()
    }
}

impl<T: Serialize, F: Fn(&Joint) -> T> Serialize for PerJoint<'_, F> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(&self.1))
    }
}

// ---- frame JSON, read ----

/// A JSON number or `null` (NaN).
type Num = Option<f64>;

fn num(v: Num) -> f64 {
    v.unwrap_or(f64::NAN)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StyleIn {
    emotion: Option<String>,
    intensity: Num,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BodyIn {
    id: u32,
    positions: Vec<[Num; 3]>,
    confidences: Vec<Num>,
    states: Vec<u8>,
    #[serde(default)]
    orientations: Option<Vec<Option<[Num; 4]>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameIn {
    time_us: i64,
    seq: u64,
    style: StyleIn,
    #[serde(deserialize_with = "at_most_max_bodies")]
    bodies: Vec<BodyIn>,
}

/// The `bodies` array, refused past [`super::MAX_BODIES`] elements as it is read (no more
/// is ever held in memory).
fn at_most_max_bodies<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<BodyIn>, D::Error> {
    struct Bounded;
    impl<'de> serde::de::Visitor<'de> for Bounded {
        type Value = Vec<BodyIn>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "an array of at most {} bodies", super::MAX_BODIES)
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Self::Value, A::Error> {
            let mut bodies = Vec::new();
            while let Some(b) = seq.next_element::<BodyIn>()? {
                if bodies.len() == super::MAX_BODIES {
                    return Err(serde::de::Error::custom(format_args!(
                        "more than {} bodies in one frame; expected at most {}",
                        super::MAX_BODIES,
                        super::MAX_BODIES
                    )));
                }
                bodies.push(b);
            }
            Ok(bodies)
        }
    }
    d.deserialize_seq(Bounded)
}

/// Streams frames into a recording: one JSON line per frame, flushed at once.
pub struct RecordingWriter<W: Write = BufWriter<File>> {
    out: W,
    label: String,
    joint_count: usize,
    frames_written: u64,
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates (truncates) `path` and writes the header line.
    pub fn create(path: &Path, header: &RecordingHeader) -> Result<Self, FormatError> {
        let label = path.display().to_string();
        let file = File::create(path).map_err(|e| FormatError::io(&label, e))?;
        RecordingWriter::new(BufWriter::with_capacity(1 << 16, file), header, &label)
    }

    /// Flushes and syncs the file to disk.
    pub fn finish(self) -> Result<(), FormatError> {
        let label = self.label.clone();
        super::sync_file(self.into_inner()?, &label)
    }
}

/// A writer's JSON error as the I/O error it is (serde_json hands back the original one:
/// "No space left on device" once, not wrapped in itself).
fn json_error(label: &str, e: serde_json::Error) -> FormatError {
    FormatError::io(label, std::io::Error::from(e))
}

impl<W: Write> RecordingWriter<W> {
    /// Writes the header line into `out`; `label` names the output in errors.
    pub fn new(mut out: W, header: &RecordingHeader, label: &str) -> Result<Self, FormatError> {
        serde_json::to_writer(&mut out, &HeaderLine::of(header))
            .map_err(|e| json_error(label, e))?;
        out.write_all(b"\n")
            .and_then(|()| out.flush())
            .map_err(|e| FormatError::io(label, e))?;
        Ok(RecordingWriter {
            out,
            label: label.to_string(),
            joint_count: header.skeleton.len(),
            frames_written: 0,
        })
    }

    /// Appends one frame as one line and flushes it. Allocates nothing. A body whose joint
    /// count is not the header skeleton's is an error, and nothing is written.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), FormatError> {
        super::check_joint_count(
            frame,
            self.joint_count,
            &self.label,
            "the recording's skeleton",
        )?;
        serde_json::to_writer(&mut self.out, &FrameOut(frame))
            .map_err(|e| json_error(&self.label, e))?;
        self.out
            .write_all(b"\n")
            .and_then(|()| self.out.flush())
            .map_err(|e| FormatError::io(&self.label, e))?;
        self.frames_written += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames_written(&self) -> u64 {
        self.frames_written
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(mut self) -> Result<W, FormatError> {
        self.out
            .flush()
            .map_err(|e| FormatError::io(&self.label, e))?;
        Ok(self.out)
    }
}

/// Writes a whole clip as a recording (header from [`RecordingHeader::for_clip`]).
pub fn write_file(path: &Path, clip: &Clip) -> Result<(), FormatError> {
    let mut w = RecordingWriter::create(path, &RecordingHeader::for_clip(clip))?;
    for f in &clip.frames {
        w.write_frame(f)?;
    }
    w.finish()
}

/// Reads a recording as a clip. Its source is the file's path, so that later errors name
/// the file being read (the header's `source`, where the frames first came from, is in
/// [`read_recording`]'s header).
pub fn read_file(path: &Path) -> Result<(Clip, ReadReport), FormatError> {
    let (_, mut clip, report) = read_recording(path)?;
    clip.source = path.display().to_string();
    Ok((clip, report))
}

/// Reads a recording with its header.
pub fn read_recording(path: &Path) -> Result<(RecordingHeader, Clip, ReadReport), FormatError> {
    let label = path.display().to_string();
    let bytes =
        crate::file_limits::read_motion_file(path).map_err(|e| FormatError::io(&label, e))?;
    parse(&bytes, &label)
}

/// A JSON error without serde_json's own " at line 1 column N" (this reader gives the
/// file's line itself), with the column kept.
fn describe(e: &serde_json::Error) -> String {
    let full = e.to_string();
    match full.rfind(" at line ") {
        Some(i) => format!("{} (column {})", &full[..i], e.column()),
        None => full,
    }
}

/// Parses a recording's bytes (`label` names it in errors).
pub fn parse(
    bytes: &[u8],
    label: &str,
) -> Result<(RecordingHeader, Clip, ReadReport), FormatError> {
    let mut report = ReadReport::default();
    // A UTF-8 byte order mark (some editors write one) is not part of the header.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(FormatError::invalid(
            label,
            format!("empty file: expected a '{FORMAT_NAME}' header line"),
        ));
    }
    let (header_bytes, mut offset) = match bytes.iter().position(|&b| b == b'\n') {
        Some(i) => (&bytes[..i], i + 1),
        None => (bytes, bytes.len()),
    };
    let header_line: HeaderLine = serde_json::from_slice(header_bytes).map_err(|e| {
        let ends_in_header = offset == bytes.len() && bytes.last() != Some(&b'\n');
        let looks_like_ours = header_bytes.starts_with(b"{\"format\":\"moodcast-recording\"");
        if ends_in_header && (e.is_eof() || looks_like_ours) {
            FormatError::parse(
                label,
                1,
                format!(
                    "the file ends inside its header (after {} bytes): not a complete recording",
                    bytes.len()
                ),
            )
        } else {
            FormatError::parse(
                label,
                1,
                format!(
                    "not a moodcast recording header (a JSON object with \"format\": \"{FORMAT_NAME}\"): {}",
                    describe(&e)
                ),
            )
        }
    })?;
    let header = header_line.into_header(label)?;
    let n = header.skeleton.len();

    let mut frames: Vec<Frame> = Vec::new();
    let mut line = 1;
    while offset < bytes.len() {
        line += 1;
        let start = offset;
        let (raw, complete) = match bytes[start..].iter().position(|&b| b == b'\n') {
            Some(i) => (&bytes[start..start + i], true),
            None => (&bytes[start..], false),
        };
        offset = start + raw.len() + usize::from(complete);
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        if raw.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let parsed: Result<FrameIn, _> = serde_json::from_slice(raw);
        let frame_in = match parsed {
            Ok(f) => {
                if !complete {
                    report.warn(format!(
                        "{label}:{line}: the last frame has no line end (byte {start}); it is complete and kept"
                    ));
                }
                f
            }
            Err(_) if !complete => {
                report.warn(format!(
                    "{label}: cut off at byte {start} (line {line}): replaying the {} complete frames before it",
                    frames.len()
                ));
                break;
            }
            Err(e) => {
                return Err(FormatError::parse(
                    label,
                    line,
                    format!("not a recording frame: {}", describe(&e)),
                ));
            }
        };
        let frame = frame_of(frame_in, n).map_err(|m| FormatError::parse(label, line, m))?;
        if let Some(prev) = frames.last()
            && frame.time_us < prev.time_us
        {
            return Err(FormatError::parse(
                label,
                line,
                format!(
                    "time_us {} is before the previous frame's {}: frames must be in time order",
                    frame.time_us, prev.time_us
                ),
            ));
        }
        frames.push(frame);
    }
    let clip = Clip {
        skeleton: header.skeleton.clone(),
        frames,
        rate_hz: header.rate_hz,
        source: header.source.clone(),
    };
    Ok((header, clip, report))
}

fn frame_of(f: FrameIn, n: usize) -> Result<Frame, String> {
    let mut bodies: Vec<Body> = Vec::with_capacity(f.bodies.len());
    for b in f.bodies {
        let id = b.id;
        if bodies.iter().any(|o| o.id == id) {
            return Err(format!(
                "body {id} appears twice in the frame; expected one entry per body id"
            ));
        }
        let count = |what: &str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(format!(
                    "body {id}: {len} {what}, but the skeleton has {n} joints"
                ))
            }
        };
        count("positions", b.positions.len())?;
        count("confidences", b.confidences.len())?;
        count("states", b.states.len())?;
        if let Some(o) = &b.orientations {
            count("orientations", o.len())?;
        }
        let mut joints = Vec::with_capacity(n);
        for k in 0..n {
            let state = TrackingState::from_kinect(i64::from(b.states[k])).ok_or_else(|| {
                format!(
                    "body {id}, joint {k}: state {} is not 0 (not tracked), 1 (inferred) or 2 (tracked)",
                    b.states[k]
                )
            })?;
            let [x, y, z] = b.positions[k];
            let orientation = b
                .orientations
                .as_ref()
                .and_then(|o| o[k])
                .map(|[x, y, z, w]| DQuat::from_xyzw(num(x), num(y), num(z), num(w)));
            joints.push(Joint {
                position: DVec3::new(num(x), num(y), num(z)),
                orientation,
                confidence: b.confidences[k].map_or(f32::NAN, |c| c as f32),
                state,
            });
        }
        bodies.push(Body { id, joints });
    }
    Ok(Frame {
        time_us: f.time_us,
        seq: f.seq,
        bodies,
        captured: None,
        style: StyleTag {
            emotion: f.style.emotion.map(Arc::from),
            intensity: f.style.intensity.map_or(f32::NAN, |i| i as f32),
            fading: None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frames(skeleton: &Skeleton) -> Vec<Frame> {
        let n = skeleton.len();
        (0..4)
            .map(|i| Frame {
                time_us: i * 33_333 + i64::from(i == 3) * 33_333,
                seq: i as u64 + u64::from(i == 3),
                bodies: (0..(1 + i as u32 % 2))
                    .map(|id| Body {
                        id: id * 7,
                        joints: (0..n)
                            .map(|k| {
                                let x = 0.1 * k as f64 + 1.0 / 3.0 + i as f64 * 1e-17;
                                Joint {
                                    position: DVec3::new(x, -x * 7.3e-5, 2.0f64.sqrt() * x),
                                    orientation: (i % 2 == 1 && k % 3 == 0)
                                        .then(|| DQuat::from_rotation_y(0.1 * k as f64 + 0.3)),
                                    confidence: [1.0, 0.3, 0.0, 0.123_456_79][k % 4],
                                    state: TrackingState::from_kinect((k % 3) as i64).unwrap(),
                                }
                            })
                            .collect(),
                    })
                    .collect(),
                captured: None,
                style: StyleTag {
                    emotion: (i > 1).then(|| Arc::from("angry \"ü\"")),
                    intensity: 0.1 * i as f32,
                    fading: None,
                },
            })
            .collect()
    }

    fn write(header: &RecordingHeader, frames: &[Frame]) -> Vec<u8> {
        let mut w = RecordingWriter::new(Vec::new(), header, "mem").unwrap();
        for f in frames {
            w.write_frame(f).unwrap();
        }
        assert_eq!(w.frames_written(), frames.len() as u64);
        w.into_inner().unwrap()
    }

    #[test]
    fn round_trip_is_exact() {
        let header = RecordingHeader::new(Skeleton::kinect_v2_arc(), 30.0, "kinect");
        let frames = frames(&header.skeleton);
        let bytes = write(&header, &frames);
        let (h, clip, report) = parse(&bytes, "mem").unwrap();
        assert!(report.warnings.is_empty());
        assert_eq!(h, header);
        assert_eq!(clip.frames, frames);
        assert_eq!(clip.source, "kinect");
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("{\"format\":\"moodcast-recording\",\"version\":1,"));
        assert!(text.lines().nth(1).unwrap().starts_with("{\"time_us\":0,\"seq\":0,\"style\":{\"emotion\":null,\"intensity\":0.0},\"bodies\":[{\"id\":0,\"positions\":[["));
    }

    #[test]
    fn a_cut_anywhere_in_the_last_line_keeps_every_earlier_frame() {
        let header = RecordingHeader::new(Arc::new(Skeleton::nite2()), 30.0, "osc:7110");
        let frames = frames(&header.skeleton);
        let bytes = write(&header, &frames);
        let last_start = bytes[..bytes.len() - 1]
            .iter()
            .rposition(|&b| b == b'\n')
            .unwrap()
            + 1;
        for cut in last_start..=bytes.len() {
            let (_, clip, report) = parse(&bytes[..cut], "cut.mcr").unwrap();
            match cut {
                c if c == last_start => {
                    assert_eq!(clip.frames, frames[..3]);
                    assert!(report.warnings.is_empty());
                }
                c if c == bytes.len() - 1 => {
                    assert_eq!(clip.frames, frames);
                    assert!(
                        report.warnings[0].contains("no line end"),
                        "{:?}",
                        report.warnings
                    );
                }
                c if c == bytes.len() => {
                    assert_eq!(clip.frames, frames);
                    assert!(report.warnings.is_empty());
                }
                _ => {
                    assert_eq!(clip.frames, frames[..3], "cut at {cut}");
                    assert_eq!(
                        report.warnings,
                        [format!(
                            "cut.mcr: cut off at byte {last_start} (line 5): replaying the 3 complete frames before it"
                        )]
                    );
                }
            }
        }
    }

    #[test]
    fn a_cut_in_the_header_is_a_clear_error() {
        let header = RecordingHeader::new(Skeleton::kinect_v2_arc(), 30.0, "kinect");
        let bytes = write(&header, &[]);
        for cut in [1, 10, bytes.len() / 2, bytes.len() - 2] {
            let e = parse(&bytes[..cut], "h.mcr").unwrap_err().to_string();
            assert!(
                e.starts_with("h.mcr:1: the file ends inside its header"),
                "{cut}: {e}"
            );
        }
        let (_, clip, _) = parse(&bytes, "h.mcr").unwrap();
        assert!(clip.frames.is_empty());
    }

    #[test]
    fn wrong_headers_and_frames_name_the_line() {
        let header = RecordingHeader::new(Skeleton::kinect_v2_arc(), 30.0, "kinect");
        let text = String::from_utf8(write(&header, &frames(&header.skeleton))).unwrap();
        let wrong = text.replacen("moodcast-recording", "other", 1);
        let e = parse(wrong.as_bytes(), "w.mcr").unwrap_err().to_string();
        assert_eq!(
            e,
            "w.mcr:1: format is 'other', expected 'moodcast-recording'"
        );
        let v2 = text.replacen("\"version\":1", "\"version\":2", 1);
        let e = parse(v2.as_bytes(), "w.mcr").unwrap_err().to_string();
        assert!(e.starts_with("w.mcr:1: recording format version 2"), "{e}");
        let bad_state = text.replacen("\"states\":[0,", "\"states\":[5,", 1);
        let e = parse(bad_state.as_bytes(), "w.mcr")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("w.mcr:2: body 0, joint 0: state 5"), "{e}");
        let mut lines: Vec<&str> = text.lines().collect();
        lines.swap(2, 3);
        let e = parse(lines.join("\n").as_bytes(), "w.mcr")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("w.mcr:4: time_us 33333 is before the previous frame's 66666"),
            "{e}"
        );
        let garbage = format!("{}\n{{\"time_us\":1}}\n", text.lines().next().unwrap());
        let e = parse(garbage.as_bytes(), "w.mcr").unwrap_err().to_string();
        assert!(
            e.starts_with("w.mcr:2: not a recording frame: missing field `seq`"),
            "{e}"
        );
    }

    #[test]
    fn a_full_disk_is_one_clear_error() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let header = RecordingHeader::new(Skeleton::kinect_v2_arc(), 30.0, "kinect");
        // Small buffer: the header fits, a frame does not.
        let out = BufWriter::with_capacity(16, full);
        let e = match RecordingWriter::new(out, &header, "/dev/full") {
            Err(e) => e,
            Ok(mut w) => w.write_frame(&frames(&header.skeleton)[0]).unwrap_err(),
        };
        let text = e.to_string();
        assert_eq!(text, "/dev/full: No space left on device (os error 28)");
        assert!(
            matches!(e, FormatError::Io { ref error, .. } if error.raw_os_error() == Some(libc::ENOSPC))
        );
    }

    #[test]
    fn non_finite_numbers_read_back_as_nan() {
        let header = RecordingHeader::new(Skeleton::kinect_v2_arc(), 30.0, "kinect");
        let mut f = frames(&header.skeleton).remove(0);
        f.bodies[0].joints[2].position.y = f64::NAN;
        f.bodies[0].joints[3].confidence = f32::INFINITY;
        let bytes = write(&header, std::slice::from_ref(&f));
        let (_, clip, _) = parse(&bytes, "mem").unwrap();
        let j = &clip.frames[0].bodies[0].joints;
        assert!(j[2].position.y.is_nan() && j[2].position.x == f.bodies[0].joints[2].position.x);
        assert!(j[3].confidence.is_nan());
    }

    proptest::proptest! {
        #[test]
        fn any_finite_numbers_round_trip_exactly(
            xyz in proptest::collection::vec(proptest::num::f64::ANY.prop_filter("finite", |v| v.is_finite()), 15 * 3),
            conf in proptest::collection::vec(proptest::num::f32::ANY.prop_filter("finite", |v| v.is_finite()), 15),
            time_us in proptest::num::i64::ANY,
            seq in proptest::num::u64::ANY,
        ) {
            let header = RecordingHeader::new(Arc::new(Skeleton::nite2()), 29.97, "p");
            let joints = (0..15)
                .map(|k| Joint {
                    position: DVec3::new(xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]),
                    orientation: (k % 2 == 0).then(|| DQuat::from_xyzw(xyz[k], xyz[k + 1], xyz[k + 2], xyz[k + 3])),
                    confidence: conf[k],
                    state: TrackingState::Inferred,
                })
                .collect();
            let frame = Frame {
                time_us,
                seq,
                bodies: vec![Body { id: u32::MAX, joints }],
                captured: None,
                style: StyleTag { emotion: Some(Arc::from("\u{1F600}\n\"")), intensity: conf[0], fading: None },
            };
            let bytes = write(&header, std::slice::from_ref(&frame));
            let (_, clip, _) = parse(&bytes, "p.mcr").unwrap();
            prop_assert_eq!(&clip.frames[0], &frame);
        }
    }
}
