//! The wide CSV export (DESIGN.md "Formats"): a header
//! `time_s,body,<Joint>.x,<Joint>.y,<Joint>.z,...` with the joint names of the clip's own
//! skeleton, then one row per body per frame: the time in seconds (exactly to the
//! microsecond), the body id, and every joint's world position in metres (shortest
//! decimal that reads back to the same `f64`; a non-finite coordinate is written `NaN`).
//!
//! [`CsvWriter`] streams frames (flushed after each one, for `stream --out`);
//! [`write_file`] writes a whole clip; [`parse`] reads an export back. The export keeps
//! times, body ids and positions; confidences, tracking states, orientations and style
//! tags are not in it, and joint parents are recovered only for the Kinect v2 and NiTE2
//! joint sets (recognised by their names).

use super::{FormatError, ReadReport};
use crate::skeleton::{
    Body, Clip, Frame, Joint, JointInfo, JointMap, KinectJoint, Skeleton, SkeletonKind, StyleTag,
    TrackingState,
};
use glam::DVec3;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

/// What the header line of an export starts with.
pub const HEADER_PREFIX: &str = "time_s,body,";

/// Name of the skeleton read back from an export whose joints are neither the Kinect v2
/// nor the NiTE2 set.
pub const EXPORT_SKELETON_NAME: &str = "csv-export";

/// True when `text` starts with an export header (what `.csv` reading dispatches on).
pub fn is_export(text: &str) -> bool {
    text.strip_prefix('\u{feff}')
        .unwrap_or(text)
        .starts_with(HEADER_PREFIX)
}

/// Streams frames into a wide CSV export, flushing after every frame.
pub struct CsvWriter<W: Write = BufWriter<File>> {
    out: W,
    label: String,
    joint_count: usize,
}

impl CsvWriter<BufWriter<File>> {
    /// Creates (truncates) `path` and writes the header for `skeleton`'s joints.
    pub fn create(path: &Path, skeleton: &Skeleton) -> Result<Self, FormatError> {
        let label = path.display().to_string();
        let file = File::create(path).map_err(|e| FormatError::io(&label, e))?;
        CsvWriter::new(BufWriter::with_capacity(1 << 16, file), skeleton, &label)
    }
}

impl<W: Write> CsvWriter<W> {
    /// Writes the header for `skeleton` into `out`; `label` names the output in errors.
    /// Joint names holding a comma, quote or line break cannot be a CSV column: error.
    pub fn new(mut out: W, skeleton: &Skeleton, label: &str) -> Result<Self, FormatError> {
        if let Some(bad) = skeleton
            .joint_names()
            .find(|n| n.contains([',', '"', '\n', '\r']))
        {
            return Err(FormatError::invalid(
                label,
                format!(
                    "joint name '{}' holds a comma, quote or line break: it cannot be a CSV column",
                    bad.escape_debug()
                ),
            ));
        }
        let io = |e| FormatError::io(label, e);
        out.write_all(b"time_s,body").map_err(io)?;
        for name in skeleton.joint_names() {
            write!(out, ",{name}.x,{name}.y,{name}.z").map_err(io)?;
        }
        out.write_all(b"\n").map_err(io)?;
        out.flush().map_err(io)?;
        Ok(CsvWriter {
            out,
            label: label.to_string(),
            joint_count: skeleton.len(),
        })
    }

    /// Writes one row per body of `frame` and flushes. Allocates nothing. A body whose
    /// joint count is not the skeleton's is an error (nothing of that frame is written).
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), FormatError> {
        super::check_joint_count(frame, self.joint_count, &self.label, "the CSV header")?;
        let label = &self.label;
        let io = |e| FormatError::io(label, e);
        for body in &frame.bodies {
            write_time(&mut self.out, frame.time_us).map_err(io)?;
            write!(self.out, ",{}", body.id).map_err(io)?;
            for j in &body.joints {
                let p = j.position;
                write!(self.out, ",{},{},{}", p.x, p.y, p.z).map_err(io)?;
            }
            self.out.write_all(b"\n").map_err(io)?;
        }
        self.out.flush().map_err(io)
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(mut self) -> Result<W, FormatError> {
        self.out
            .flush()
            .map_err(|e| FormatError::io(&self.label, e))?;
        Ok(self.out)
    }
}

impl CsvWriter<BufWriter<File>> {
    /// Flushes and syncs the file to disk.
    pub fn finish(self) -> Result<(), FormatError> {
        let label = self.label.clone();
        super::sync_file(self.into_inner()?, &label)
    }
}

/// Writes `time_us` as seconds with exactly six decimals (`-0.000001`, `12.345678`).
fn write_time(out: &mut impl Write, time_us: i64) -> std::io::Result<()> {
    let sign = if time_us < 0 { "-" } else { "" };
    let abs = time_us.unsigned_abs();
    write!(out, "{sign}{}.{:06}", abs / 1_000_000, abs % 1_000_000)
}

/// Reads `text` as seconds back into microseconds: exact for up to six decimals, rounded
/// to the nearest microsecond otherwise.
fn parse_time_us(text: &str) -> Option<i64> {
    let (neg, digits) = match text.strip_prefix('-') {
        Some(d) => (true, d),
        None => (false, text),
    };
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    let plain = !int.is_empty()
        && int.len() <= 12
        && frac.len() <= 6
        && int.bytes().all(|b| b.is_ascii_digit())
        && frac.bytes().all(|b| b.is_ascii_digit());
    if plain {
        let whole: i64 = int.parse().ok()?;
        let mut micros: i64 = if frac.is_empty() {
            0
        } else {
            frac.parse().ok()?
        };
        for _ in frac.len()..6 {
            micros *= 10;
        }
        let v = whole.checked_mul(1_000_000)?.checked_add(micros)?;
        return Some(if neg { -v } else { v });
    }
    let s: f64 = text.parse().ok()?;
    let us = (s * 1e6).round();
    (us.is_finite() && us.abs() < 9.0e18).then_some(us as i64)
}

/// Writes a whole clip as a wide CSV export.
pub fn write_file(path: &Path, clip: &Clip) -> Result<(), FormatError> {
    let mut w = CsvWriter::create(path, &clip.skeleton)?;
    for f in &clip.frames {
        w.write_frame(f)?;
    }
    w.finish()
}

/// The skeleton an export's joint names stand for: Kinect v2 or NiTE2 when the names are
/// exactly theirs; otherwise unconnected joints (kind `Other`) mapped onto Kinect v2 by a
/// shipped joint map that fits, else by Kinect SDK names.
fn skeleton_for(names: Vec<String>, label: &str) -> Result<(Arc<Skeleton>, bool), FormatError> {
    let kinect = Skeleton::kinect_v2_arc();
    if names.iter().map(String::as_str).eq(kinect.joint_names()) {
        return Ok((kinect, true));
    }
    let nite = Skeleton::nite2();
    if names.iter().map(String::as_str).eq(nite.joint_names()) {
        return Ok((Arc::new(nite), true));
    }
    let joints = names
        .into_iter()
        .map(|name| JointInfo {
            kinect: KinectJoint::from_name(&name),
            name,
            parent: None,
        })
        .collect();
    let bare = Skeleton::new(SkeletonKind::Other, EXPORT_SKELETON_NAME, joints)
        .map_err(|e| FormatError::parse(label, 1, format!("header: {e}")))?;
    let skeleton = match JointMap::detect(&bare) {
        Some(map) => map
            .apply(&bare)
            .map_err(|e| FormatError::invalid(label, e.to_string()))?,
        None => bare,
    };
    Ok((Arc::new(skeleton), false))
}

/// Parses a wide CSV export (`label` names it in errors and becomes the clip's source).
/// Consecutive rows with the same time form one frame; `seq` counts frames from 0; the
/// rate is estimated from the times (30 Hz when there are fewer than two frames). A
/// `NaN` coordinate reads as a not-tracked joint.
pub fn parse(text: &str, label: &str) -> Result<(Clip, ReadReport), FormatError> {
    let mut report = ReadReport::default();
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = super::numbered_lines(text);
    let header = lines.next().map_or("", |(_, l)| l);
    let Some(columns) = header.strip_prefix(HEADER_PREFIX) else {
        return Err(FormatError::parse(
            label,
            1,
            format!("expected a header starting '{HEADER_PREFIX}'"),
        ));
    };
    let cols: Vec<&str> = columns.split(',').collect();
    if !cols.len().is_multiple_of(3) {
        return Err(FormatError::parse(
            label,
            1,
            format!(
                "{} joint columns, expected three (.x, .y, .z) per joint",
                cols.len()
            ),
        ));
    }
    let mut names = Vec::with_capacity(cols.len() / 3);
    for (k, triple) in cols.chunks(3).enumerate() {
        let name = triple[0].strip_suffix(".x");
        let ok = name.is_some_and(|n| {
            !n.is_empty()
                && triple[1].strip_suffix(".y") == Some(n)
                && triple[2].strip_suffix(".z") == Some(n)
        });
        match (ok, name) {
            (true, Some(n)) => names.push(n.to_string()),
            _ => {
                return Err(FormatError::parse(
                    label,
                    1,
                    format!(
                        "columns {}..{} are '{}', expected '<Joint>.x,<Joint>.y,<Joint>.z'",
                        3 + 3 * k,
                        5 + 3 * k,
                        triple.join(",").escape_debug()
                    ),
                ));
            }
        }
    }
    let (skeleton, connected) = skeleton_for(names, label)?;
    if !connected {
        report.warn(format!(
            "{label}: the CSV export does not carry joint parents: skeleton '{EXPORT_SKELETON_NAME}' has {} unconnected joints",
            skeleton.len()
        ));
    }
    let n = skeleton.len();

    let mut frames: Vec<Frame> = Vec::new();
    for (line, row) in lines {
        if row.trim().is_empty() {
            continue;
        }
        let err = |message: String| FormatError::parse(label, line, message);
        let mut fields = row.split(',');
        let t = fields.next().unwrap_or("").trim();
        let time_us = parse_time_us(t).ok_or_else(|| {
            err(format!(
                "time_s '{}' is not a time in seconds",
                t.escape_debug()
            ))
        })?;
        let b = fields.next().unwrap_or("").trim();
        let id: u32 = b.parse().map_err(|_| {
            err(format!(
                "body '{}' is not a body id (a whole number)",
                b.escape_debug()
            ))
        })?;
        let mut joints = Vec::with_capacity(n);
        let mut xyz = [0.0; 3];
        for (c, f) in fields.enumerate() {
            if c >= 3 * n {
                return Err(err(format!("more than the header's {} columns", 2 + 3 * n)));
            }
            xyz[c % 3] = f.trim().parse::<f64>().map_err(|_| {
                err(format!(
                    "column {} ({}): '{}' is not a number",
                    3 + c,
                    cols[c],
                    f.escape_debug()
                ))
            })?;
            if c % 3 == 2 {
                let p = DVec3::from_array(xyz);
                joints.push(if p.is_finite() {
                    Joint::tracked(p)
                } else {
                    Joint {
                        position: p,
                        orientation: None,
                        confidence: 0.0,
                        state: TrackingState::NotTracked,
                    }
                });
            }
        }
        if joints.len() != n || xyz.is_empty() {
            return Err(err(format!(
                "{} joints' worth of columns, expected {n} (the header's)",
                joints.len()
            )));
        }
        add_row(&mut frames, Body { id, joints }, time_us, t).map_err(err)?;
    }
    let rate_hz = Clip::estimate_rate(&frames).unwrap_or(30.0);
    Ok((
        Clip {
            skeleton,
            frames,
            rate_hz,
            source: label.to_string(),
        },
        report,
    ))
}

/// Adds one row's body to the frame at `time_us` (`t` as written), or starts that frame;
/// the message of what is wrong otherwise.
fn add_row(frames: &mut Vec<Frame>, body: Body, time_us: i64, t: &str) -> Result<(), String> {
    let id = body.id;
    match frames.last_mut() {
        Some(f) if f.time_us == time_us => {
            if f.body(id).is_some() {
                return Err(format!("body {id} appears twice at time_s {t}"));
            }
            if f.bodies.len() >= super::MAX_BODIES {
                return Err(format!(
                    "more than {} bodies at time_s {t}; expected at most {} bodies in a frame",
                    super::MAX_BODIES,
                    super::MAX_BODIES
                ));
            }
            f.bodies.push(body);
        }
        Some(f) if f.time_us > time_us => {
            return Err(format!(
                "time_s {t} is before the previous row's ({} µs): rows must be in time order",
                f.time_us
            ));
        }
        _ => frames.push(Frame {
            time_us,
            seq: frames.len() as u64,
            bodies: vec![body],
            captured: None,
            style: StyleTag::default(),
        }),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn clip() -> Clip {
        let skeleton = Skeleton::kinect_v2_arc();
        let frame = |t: i64, ids: &[u32]| Frame {
            time_us: t,
            seq: 0,
            bodies: ids
                .iter()
                .map(|&id| Body {
                    id,
                    joints: (0..25)
                        .map(|j| {
                            Joint::tracked(DVec3::new(j as f64 * 0.1, -1e-7, 1.0 / 3.0 + id as f64))
                        })
                        .collect(),
                })
                .collect(),
            captured: None,
            style: StyleTag::default(),
        };
        Clip {
            skeleton,
            frames: vec![frame(0, &[0]), frame(33_333, &[0, 4]), frame(66_667, &[4])],
            rate_hz: 30.0,
            source: "test".into(),
        }
    }

    #[test]
    fn header_rows_and_exact_round_trip() {
        let c = clip();
        let mut w = CsvWriter::new(Vec::new(), &c.skeleton, "mem").unwrap();
        for f in &c.frames {
            w.write_frame(f).unwrap();
        }
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let mut lines = text.lines();
        assert!(
            lines
                .next()
                .unwrap()
                .starts_with("time_s,body,SpineBase.x,SpineBase.y,SpineBase.z,SpineMid.x")
        );
        assert!(
            lines
                .next()
                .unwrap()
                .starts_with("0.000000,0,0,-0.0000001,0.3333333333333333,0.1,")
        );
        assert!(lines.next().unwrap().starts_with("0.033333,0,"));
        assert_eq!(text.lines().count(), 5);
        assert!(is_export(&text));
        let (back, report) = parse(&text, "mem").unwrap();
        assert!(report.warnings.is_empty());
        assert!(Arc::ptr_eq(&back.skeleton, &c.skeleton));
        assert_eq!(back.frames.len(), 3);
        for (a, b) in c.frames.iter().zip(&back.frames) {
            assert_eq!(a.time_us, b.time_us);
            assert_eq!(a.bodies, b.bodies);
        }
        assert_eq!(back.frames[2].seq, 2);
    }

    #[test]
    fn times_read_back_exactly() {
        for t in [0, 1, -1, 999_999, 1_000_000, 123_456_789_012, -5_000_001] {
            let mut s = Vec::new();
            write_time(&mut s, t).unwrap();
            assert_eq!(parse_time_us(std::str::from_utf8(&s).unwrap()), Some(t));
        }
        assert_eq!(parse_time_us("1.5e-3"), Some(1500));
        assert_eq!(parse_time_us("0.1234567"), Some(123_457));
        assert_eq!(parse_time_us("abc"), None);
        assert_eq!(parse_time_us("inf"), None);
    }

    #[test]
    fn other_skeletons_come_back_unconnected_with_a_warning() {
        let bvh = Skeleton::new(
            SkeletonKind::Bvh,
            "Hips",
            vec![
                JointInfo {
                    name: "Hips".into(),
                    parent: None,
                    kinect: None,
                },
                JointInfo {
                    name: "Head".into(),
                    parent: Some(0),
                    kinect: None,
                },
            ],
        )
        .unwrap();
        let text = "time_s,body,Hips.x,Hips.y,Hips.z,Head.x,Head.y,Head.z\n0.5,2,1,2,3,NaN,5,6\n";
        let mut w = CsvWriter::new(Vec::new(), &bvh, "mem").unwrap();
        w.write_frame(&Frame::default()).unwrap();
        assert_eq!(
            String::from_utf8(w.into_inner().unwrap()).unwrap(),
            text.lines().next().unwrap().to_string() + "\n"
        );
        let (c, report) = parse(text, "x.csv").unwrap();
        assert_eq!(report.warnings.len(), 1);
        assert_eq!(c.skeleton.kind(), SkeletonKind::Other);
        assert_eq!(c.skeleton.bones().count(), 0);
        assert_eq!(c.frames[0].time_us, 500_000);
        assert_eq!(c.frames[0].bodies[0].id, 2);
        assert_eq!(
            c.frames[0].bodies[0].joints[1].state,
            TrackingState::NotTracked
        );
    }

    #[test]
    fn bad_rows_name_line_and_column() {
        let h = "time_s,body,A.x,A.y,A.z\n";
        let e = parse(&format!("{h}0,0,1,2\n"), "x.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.csv:2: 0 joints' worth"), "{e}");
        let e = parse(&format!("{h}0,0,1,2,x\n"), "x.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("x.csv:2: column 5 (A.z): 'x' is not a number"),
            "{e}"
        );
        let e = parse(&format!("{h}1,0,1,2,3\n0.5,0,1,2,3\n"), "x.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.csv:3: time_s 0.5 is before"), "{e}");
        let e = parse("time_s,body,A.x,B.y,A.z\n", "x.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.csv:1: columns 3..5"), "{e}");
    }

    proptest::proptest! {
        #[test]
        fn any_finite_position_and_time_round_trips_exactly(
            xyz in proptest::collection::vec(proptest::num::f64::ANY.prop_filter("finite", |v| v.is_finite()), 75),
            time_us in -(1i64 << 52)..(1i64 << 52),
            id in proptest::num::u32::ANY,
        ) {
            let skeleton = Skeleton::kinect_v2_arc();
            let frame = Frame {
                time_us,
                seq: 0,
                bodies: vec![Body {
                    id,
                    joints: xyz.chunks(3).map(|c| Joint::tracked(DVec3::new(c[0], c[1], c[2]))).collect(),
                }],
                captured: None,
                style: StyleTag::default(),
            };
            let mut w = CsvWriter::new(Vec::new(), &skeleton, "mem").unwrap();
            w.write_frame(&frame).unwrap();
            let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
            let (clip, _) = parse(&text, "p.csv").unwrap();
            prop_assert_eq!(clip.frames[0].time_us, time_us);
            prop_assert_eq!(&clip.frames[0].bodies, &frame.bodies);
        }
    }
}
