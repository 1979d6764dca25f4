//! Kinect v2 body frames as Microsoft's KinectReader writes them (LabanotationSuite): one
//! frame a line, no header, a timestamp in 100 ns ticks (arbitrary origin), then 25 ×
//! (X, Y, Z, trackingState) in SDK `JointType` order, camera space in metres; every line
//! ends with a comma; LF or CRLF.
//!
//! Times are kept as recorded: `time_us` counts from the first frame, and `seq` is the
//! frame number at the nominal 30 Hz computed from the timestamps, so a dropped frame
//! shows as a jump in `seq` (and as a gap in [`Clip::gaps`]). The tracking state maps to
//! a confidence: tracked 1.0, inferred [`INFERRED_CONFIDENCE`], not tracked 0.0.
//!
//! [`read_file`] also reads back moodcast's wide CSV export (first line starting
//! `time_s,body,`), so that a `.csv` written by moodcast converts again.

use super::{FormatError, ReadReport, csv_export, numbered_lines, read_text};
use crate::skeleton::{
    Body, Clip, Frame, Joint, KINECT_JOINT_COUNT, KinectJoint, Skeleton, StyleTag, TrackingState,
};
use glam::DVec3;
use std::path::Path;

/// Nominal Kinect v2 body frame rate, Hz.
pub const KINECT_RATE_HZ: f64 = 30.0;

/// Kinect ticks per second (100 ns units).
const TICKS_PER_S: i128 = 10_000_000;

/// Confidence given to an inferred joint (the SDK estimated it from its neighbours).
pub const INFERRED_CONFIDENCE: f32 = 0.3;

/// Fields of a frame line: the timestamp and 25 × 4 joint fields.
const FIELDS: usize = 1 + 4 * KINECT_JOINT_COUNT;

/// Reads a `.csv` file: Kinect v2 body frames, or moodcast's wide CSV export when the
/// first line starts with `time_s,body,`.
pub fn read_file(path: &Path) -> Result<(Clip, ReadReport), FormatError> {
    let label = path.display().to_string();
    let text = read_text(path)?;
    // A UTF-8 byte order mark (spreadsheet programs write one) is not part of the data.
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    if csv_export::is_export(text) {
        csv_export::parse(text, &label)
    } else {
        parse(text, &label)
    }
}

/// A jump forward of more than this, ticks (10 s), that the next line undoes (its
/// timestamp is back before the jump) is one bad timestamp: that line is skipped.
const OUTLIER_JUMP_TICKS: i128 = 10 * TICKS_PER_S;

/// Parses Kinect v2 CSV text (`label` names it in errors and becomes the clip's source).
/// Lines whose timestamp is not after the previous frame's are skipped with a warning, and
/// so is a line whose timestamp jumps ahead (more than 10 s) when the next line's goes back
/// before the jump: one absurd timestamp does not make every later line "too early".
pub fn parse(text: &str, label: &str) -> Result<(Clip, ReadReport), FormatError> {
    let mut report = ReadReport::default();
    let mut frames: Vec<Frame> = Vec::new();
    let mut first_tick: Option<i64> = None;
    let mut last_tick = i64::MIN;
    let mut rows = rows_of(text, label)?;
    for k in 0..rows.len() {
        let (line, tick) = (rows[k].0, rows[k].1);
        let err = |message: String| FormatError::parse(label, line, message);
        if tick <= last_tick {
            report.warn(format!(
                "{label}:{line}: timestamp {tick} is not after the previous frame's {last_tick}: line skipped"
            ));
            continue;
        }
        if last_tick != i64::MIN
            && i128::from(tick) - i128::from(last_tick) > OUTLIER_JUMP_TICKS
            && let Some((next_line, next_tick)) = rows.get(k + 1).map(|r| (r.0, r.1))
            && next_tick > last_tick
            && next_tick < tick
        {
            report.warn(format!(
                "{label}:{line}: timestamp {tick} jumps {} s ahead of the previous frame's and line {next_line} comes back: a bad timestamp, line skipped",
                short_seconds((i128::from(tick) - i128::from(last_tick)) as f64 / TICKS_PER_S as f64)
            ));
            continue;
        }
        last_tick = tick;
        let t0 = *first_tick.get_or_insert(tick);
        let elapsed = i128::from(tick) - i128::from(t0);
        let time_us = i64::try_from((elapsed + 5) / 10)
            .map_err(|_| err(format!("timestamp {tick} is too far from the first ({t0})")))?;
        let nominal_seq = (elapsed * 30 + TICKS_PER_S / 2) / TICKS_PER_S;
        let seq = match frames.last() {
            Some(prev) => u64::try_from(nominal_seq)
                .unwrap_or(u64::MAX)
                .max(prev.seq + 1),
            None => 0,
        };
        frames.push(Frame {
            time_us,
            seq,
            bodies: vec![Body {
                id: 0,
                joints: std::mem::take(&mut rows[k].2),
            }],
            captured: None,
            style: StyleTag::default(),
        });
    }
    if frames.is_empty() {
        return Err(FormatError::invalid(
            label,
            "no frames: expected lines of a timestamp and 25 × (x, y, z, tracking state), as Kinect v2 KinectReader writes them",
        ));
    }
    Ok((
        Clip {
            skeleton: Skeleton::kinect_v2_arc(),
            frames,
            rate_hz: KINECT_RATE_HZ,
            source: label.to_string(),
        },
        report,
    ))
}

/// Seconds in few digits: "3.2", "1e+09".
fn short_seconds(s: f64) -> String {
    if s < 1e6 {
        format!("{s:.1}")
    } else {
        format!("{s:.1e}")
    }
}

/// Every frame line of `text` as (line number, timestamp, joints), in file order.
fn rows_of(text: &str, label: &str) -> Result<Vec<(usize, i64, Vec<Joint>)>, FormatError> {
    let mut rows = Vec::new();
    for (line, row) in numbered_lines(text.strip_prefix('\u{feff}').unwrap_or(text)) {
        if row.trim().is_empty() {
            continue;
        }
        let err = |message: String| FormatError::parse(label, line, message);
        let mut fields = row.split(',');
        let tick_text = fields.next().unwrap_or("").trim();
        let tick: i64 = tick_text.parse().map_err(|_| {
            err(format!(
                "timestamp '{}' is not a whole number of 100 ns ticks",
                shorten(tick_text)
            ))
        })?;
        let mut joints = Vec::with_capacity(KINECT_JOINT_COUNT);
        for j in 0..KINECT_JOINT_COUNT {
            let mut xyz = [0.0; 3];
            for (axis, v) in xyz.iter_mut().enumerate() {
                let field = 2 + 4 * j + axis;
                let Some(f) = fields.next() else {
                    return Err(err(wrong_count(field - 1)));
                };
                *v = f
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        err(format!(
                            "field {field} ({}.{}): '{}' is not a finite number",
                            joint_name(j),
                            ["x", "y", "z"][axis],
                            shorten(f)
                        ))
                    })?;
            }
            let field = 5 + 4 * j;
            let Some(s) = fields.next() else {
                return Err(err(wrong_count(field - 1)));
            };
            let state = s
                .trim()
                .parse::<i64>()
                .ok()
                .and_then(TrackingState::from_kinect)
                .ok_or_else(|| {
                    err(format!(
                        "field {field} ({} tracking state): '{}' is not 0 (not tracked), 1 (inferred) or 2 (tracked)",
                        joint_name(j),
                        shorten(s)
                    ))
                })?;
            joints.push(Joint {
                position: DVec3::from_array(xyz),
                orientation: None,
                confidence: confidence_of(state),
                state,
            });
        }
        // The trailing comma leaves one empty field; anything more is an error.
        let extra: Vec<&str> = fields.collect();
        if !(extra.is_empty() || (extra.len() == 1 && extra[0].trim().is_empty())) {
            let trailing_empty = extra.last().is_some_and(|f| f.trim().is_empty());
            return Err(err(wrong_count(
                FIELDS + extra.len() - usize::from(trailing_empty),
            )));
        }

        rows.push((line, tick, joints));
    }
    Ok(rows)
}

/// The confidence that stands for a Kinect tracking state.
pub fn confidence_of(state: TrackingState) -> f32 {
    match state {
        TrackingState::Tracked => 1.0,
        TrackingState::Inferred => INFERRED_CONFIDENCE,
        TrackingState::NotTracked => 0.0,
    }
}

fn joint_name(j: usize) -> &'static str {
    KinectJoint::from_index(j).map_or("?", KinectJoint::name)
}

fn wrong_count(found: usize) -> String {
    format!(
        "{found} fields, expected {FIELDS} (a timestamp and 25 joints × x, y, z, tracking state; a trailing comma is allowed)"
    )
}

fn shorten(s: &str) -> String {
    let t: String = s.chars().take(40).collect();
    t.escape_debug().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(tick: i64, state: u8) -> String {
        joints_line(tick, state, 25)
    }

    fn joints_line(tick: i64, state: u8, joints: usize) -> String {
        let mut s = tick.to_string();
        for j in 0..joints {
            s.push_str(&format!(",{},{},-0,{state}", j as f64 * 0.1, 1e-1));
        }
        s.push(',');
        s
    }

    #[test]
    fn times_come_from_ticks_and_gaps_show_in_seq() {
        let text = format!(
            "{}\r\n{}\r\n{}\r\n",
            line(89_810_293_609, 2),
            line(89_810_293_609 + 333_333, 1),
            line(89_810_293_609 + 1_000_000, 0)
        );
        let (clip, report) = parse(&text, "k.csv").unwrap();
        assert!(report.warnings.is_empty());
        let times: Vec<_> = clip.frames.iter().map(|f| f.time_us).collect();
        assert_eq!(times, [0, 33_333, 100_000]);
        let seqs: Vec<_> = clip.frames.iter().map(|f| f.seq).collect();
        assert_eq!(seqs, [0, 1, 3]);
        let j = clip.frames[1].bodies[0].joints[3];
        assert_eq!(j.position, DVec3::new(0.30000000000000004, 0.1, 0.0));
        assert_eq!(
            (j.state, j.confidence),
            (TrackingState::Inferred, INFERRED_CONFIDENCE)
        );
        let j = clip.frames[2].bodies[0].joints[0];
        assert_eq!((j.state, j.confidence), (TrackingState::NotTracked, 0.0));
        let gaps = clip.gaps();
        assert_eq!(gaps.len(), 1);
        assert_eq!(gaps[0].0, 2);
        assert!((gaps[0].1 - 0.066667).abs() < 1e-9);
    }

    #[test]
    fn a_repeated_timestamp_is_skipped_with_a_warning() {
        let text = format!("{}\n{}\n{}\n", line(10, 2), line(10, 2), line(333_343, 2));
        let (clip, report) = parse(&text, "k.csv").unwrap();
        assert_eq!(clip.frames.len(), 2);
        assert!(
            report.warnings[0].starts_with("k.csv:2: timestamp 10"),
            "{:?}",
            report.warnings
        );
    }

    #[test]
    fn short_rows_and_bad_states_name_line_and_field() {
        let short = joints_line(10, 2, 24);
        let e = parse(&format!("{}\n{short}\n", line(0, 2)), "k.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("k.csv:2: field 98 (ThumbRight.x): '' is not a finite number"),
            "{e}"
        );
        let short = joints_line(10, 2, 24).trim_end_matches(',').to_string();
        let e = parse(&format!("{}\n{short}\n", line(0, 2)), "k.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("k.csv:2: 97 fields, expected 101"), "{e}");
        let long = format!("{}1,", line(10, 2));
        let e = parse(&long, "k.csv").unwrap_err().to_string();
        assert!(e.starts_with("k.csv:1: 102 fields, expected 101"), "{e}");
        let e = parse(&line(0, 7), "k.csv").unwrap_err().to_string();
        assert!(
            e.starts_with("k.csv:1: field 5 (SpineBase tracking state): '7'"),
            "{e}"
        );
    }
}
