//! BVH reader: the hierarchy (any channel count and order per joint, any Euler order,
//! End Sites, several ROOTs), the motion table, and forward kinematics to world positions
//! in metres.
//!
//! Conventions, chosen to match the files moodcast meets (Bandai Namco, CMU, Blender and
//! MotionBuilder exports):
//! - A joint's local translation is its `OFFSET`, with each position channel
//!   (`Xposition`, ...) *replacing* that component when the joint has one. The Bandai
//!   files give every joint six channels whose position values repeat the offset, and
//!   their `Hips` offset equals its first-frame position: adding would double it.
//! - Rotation channels compose in the order written, intrinsically (the BVH convention):
//!   `CHANNELS 3 Zrotation Xrotation Yrotation` is `R = Rz · Rx · Ry`, angles in degrees.
//!   Translation applies before rotation, wherever the position channels stand.
//! - World transform of a joint: `p = p_parent + R_parent · t`, `R = R_parent · R_local`;
//!   every joint that moves composes (in some Bandai clips joint_Root moves as well as Hips).
//! - End Sites become joints named `<parent>_End` (then `<parent>_End2`, ... if taken).
//! - Axes are kept (BVH is Y up, like moodcast's world). The length unit comes from
//!   [`ReadOptions::bvh_unit_m`], else the joint map's `unit_m`, else [`guess_unit_m`].

mod motion;

use super::{FormatError, ReadOptions, ReadReport, read_text};
use crate::skeleton::{
    Body, Clip, Frame, Joint, JointInfo, JointMap, Skeleton, SkeletonKind, StyleTag,
};
use glam::{DQuat, DVec3};
use std::path::Path;
use std::sync::Arc;

/// One BVH channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    /// All channels, in the order of their names' usual listing.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// The channel named `name` (case-insensitive: `Xrotation`, `XROTATION`, ...).
    pub fn from_name(name: &str) -> Option<Channel> {
        Self::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// The name as BVH writes it (`"Xposition"`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// True for the three position channels.
    pub fn is_position(self) -> bool {
        matches!(
            self,
            Channel::Xposition | Channel::Yposition | Channel::Zposition
        )
    }
}

/// One joint (or End Site) of a BVH hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// The joint's name; End Sites are named `<parent>_End`.
    pub name: String,
    /// Index of the parent joint; `None` for a ROOT. Parents precede children.
    pub parent: Option<usize>,
    /// `OFFSET` from the parent, file units.
    pub offset: DVec3,
    /// `CHANNELS` in the order written (empty for End Sites).
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel in a motion row.
    pub first_channel: usize,
    /// True for an `End Site`.
    pub is_end_site: bool,
    /// Line (1-based) where the joint is declared.
    pub line: usize,
}

/// A parsed BVH file: hierarchy and motion table, in file units and degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhFile {
    /// Joints and End Sites in file order (depth first; parents before children).
    pub joints: Vec<BvhJoint>,
    /// Channels per motion row (the sum over all joints).
    pub channel_count: usize,
    /// `Frame Time:`, seconds.
    pub frame_time_s: f64,
    /// Motion values, frame-major: frame `i` is `motion[i*channel_count..(i+1)*channel_count]`
    /// (positions in file units, rotations in degrees).
    pub motion: Vec<f64>,
}

/// Reads a BVH file into a clip of world positions in metres.
pub fn read_file(path: &Path, options: &ReadOptions) -> Result<(Clip, ReadReport), FormatError> {
    let label = path.display().to_string();
    let text = read_text(path)?;
    parse(&text, &label, options)
}

/// Parses BVH text (`label` names it in errors and becomes the clip's source) into a clip
/// of world positions in metres.
pub fn parse(
    text: &str,
    label: &str,
    options: &ReadOptions,
) -> Result<(Clip, ReadReport), FormatError> {
    BvhFile::parse(text, label)?.to_clip(label, options)
}

/// Typical largest extent of a person's posed figure (standing height, arm span), metres:
/// what [`guess_unit_m`] scales a figure to.
const TYPICAL_FIGURE_M: f64 = 1.7;

/// Length units BVH files are written in, metres per unit: metres, the CMU
/// conversions' (inches / 0.45), inches, centimetres, millimetres.
const CANDIDATE_UNITS_M: [(f64, &str); 5] = [
    (1.0, "metres"),
    (0.0254 / 0.45, "CMU units (inches / 0.45)"),
    (0.0254, "inches"),
    (0.01, "centimetres"),
    (0.001, "millimetres"),
];

/// Guesses a BVH length unit (metres per unit) from the size of the figure: the largest
/// side of the bounding box of the first frame's pose (of the rest pose when there are no
/// frames) is taken to be a person's height or arm span, about 1.7 m, and the candidate
/// unit (metres, CMU units, inches, centimetres, millimetres) that brings it closest to
/// that, on a log scale, wins. Returns the unit and its name. A figure of zero size is
/// taken to be in metres.
pub fn guess_unit_m(file: &BvhFile) -> (f64, &'static str) {
    let n = file.joints.len();
    let mut positions = vec![DVec3::ZERO; n];
    let mut rotations = vec![DQuat::IDENTITY; n];
    if file.frame_count() > 0 {
        file.pose(0, &mut positions, &mut rotations);
    } else {
        file.rest_pose(&mut positions);
    }
    let (lo, hi) = positions
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let extent = (hi - lo).max_element();
    if !(extent.is_finite() && extent > 0.0) {
        return CANDIDATE_UNITS_M[0];
    }
    CANDIDATE_UNITS_M
        .into_iter()
        .min_by(|a, b| {
            let da = (extent * a.0 / TYPICAL_FIGURE_M).ln().abs();
            let db = (extent * b.0 / TYPICAL_FIGURE_M).ln().abs();
            da.total_cmp(&db)
        })
        .unwrap_or(CANDIDATE_UNITS_M[0])
}

/// Splits text into whitespace-separated tokens with their 1-based line numbers; `{` and
/// `}` are tokens of their own even when glued to a word.
struct Lexer<'a> {
    lines: std::str::Split<'a, char>,
    rest: &'a str,
    line: usize,
    /// Line of the last token returned (where an unexpected end of file is reported).
    last: usize,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Lexer<'a> {
        Lexer {
            lines: text.split('\n'),
            rest: "",
            line: 0,
            last: 1,
        }
    }

    fn next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            let r = self.rest.trim_start();
            if r.is_empty() {
                self.rest = self.lines.next()?;
                self.line += 1;
                continue;
            }
            self.last = self.line;
            if r.starts_with(['{', '}']) {
                self.rest = &r[1..];
                return Some((self.line, &r[..1]));
            }
            let end = r
                .find(|c: char| c.is_whitespace() || c == '{' || c == '}')
                .unwrap_or(r.len());
            self.rest = &r[end..];
            return Some((self.line, &r[..end]));
        }
    }

    /// The rest of the current line up to a `{` (trimmed), consumed: a joint's name.
    fn name(&mut self) -> &'a str {
        let end = self.rest.find('{').unwrap_or(self.rest.len());
        let name = self.rest[..end].trim();
        self.rest = &self.rest[end..];
        name
    }

    /// True when nothing but whitespace is left on the current line.
    fn line_is_done(&self) -> bool {
        self.rest.trim().is_empty()
    }

    /// The remaining lines, with their 1-based numbers.
    fn remaining_lines(self) -> impl Iterator<Item = (usize, &'a str)> {
        let first = self.line + 1;
        self.lines.enumerate().map(move |(k, l)| (first + k, l))
    }
}

/// Most joints (End Sites included) a BVH hierarchy may have: real skeletons have tens
/// (a hundred or two with fingers and face), and every later step scales with the count.
pub const MAX_JOINTS: usize = 1024;

struct Parser<'a, 'l> {
    lex: Lexer<'a>,
    label: &'l str,
    /// Length of the whole text, bytes (bounds what the motion table may reserve).
    text_len: usize,
}

/// Prints a token for an error message, shortened and with control characters escaped.
fn show(tok: &str) -> String {
    let mut s: String = tok
        .chars()
        .take(40)
        .collect::<String>()
        .escape_debug()
        .to_string();
    if tok.chars().count() > 40 {
        s.push_str("...");
    }
    s
}

impl<'a> Parser<'a, '_> {
    fn err(&self, line: usize, message: impl Into<String>) -> FormatError {
        FormatError::parse(self.label, line.max(1), message)
    }

    fn next(&mut self, expected: &str) -> Result<(usize, &'a str), FormatError> {
        let line = self.lex.last;
        self.lex.next().ok_or_else(|| {
            self.err(
                line,
                format!("the file ends here, but {expected} was expected"),
            )
        })
    }

    fn number(&mut self, what: &str) -> Result<f64, FormatError> {
        let (line, tok) = self.next(what)?;
        parse_number(tok).ok_or_else(|| {
            self.err(
                line,
                format!("{what}: '{}' is not a finite number", show(tok)),
            )
        })
    }

    /// The whole file: the hierarchy, the frame count, the frame time, the frame rows.
    fn file(mut self) -> Result<BvhFile, FormatError> {
        let (joints, channel_count) = self.hierarchy()?;
        let declared = self.frame_count()?;
        let (frame_time_s, time_line) = self.frame_time()?;
        let motion = self.motion(declared, channel_count, time_line)?;
        Ok(BvhFile {
            joints,
            channel_count,
            frame_time_s,
            motion,
        })
    }

    /// `HIERARCHY`, then each ROOT up to `MOTION`: the joints (names checked unique) and
    /// the total channel count.
    fn hierarchy(&mut self) -> Result<(Vec<BvhJoint>, usize), FormatError> {
        match self.lex.next() {
            None => {
                return Err(self.err(1, "empty file: expected a BVH file starting with HIERARCHY"));
            }
            Some((_, t)) if t.eq_ignore_ascii_case("HIERARCHY") => {}
            Some((line, t)) => {
                return Err(self.err(
                    line,
                    format!(
                        "expected HIERARCHY at the start of a BVH file, found '{}'",
                        show(t)
                    ),
                ));
            }
        }
        let mut joints: Vec<BvhJoint> = Vec::new();
        let mut channel_count = 0usize;
        loop {
            let (line, tok) = self.next("ROOT or MOTION")?;
            if tok.eq_ignore_ascii_case("ROOT") {
                self.joint(line, None, &mut joints, &mut channel_count)?;
            } else if tok.eq_ignore_ascii_case("MOTION") {
                if joints.is_empty() {
                    return Err(self.err(line, "MOTION before any ROOT: the hierarchy is empty"));
                }
                break;
            } else {
                return Err(self.err(
                    line,
                    format!("expected ROOT or MOTION, found '{}'", show(tok)),
                ));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for j in &joints {
            if !seen.insert(j.name.as_str()) {
                return Err(self.err(
                    j.line,
                    format!("joint name '{}' is used twice", show(&j.name)),
                ));
            }
        }

        Ok((joints, channel_count))
    }

    /// `Frames: N` (also `Frames:N`, `Frames : N`): the declared frame count.
    fn frame_count(&mut self) -> Result<usize, FormatError> {
        let (line, tok) = self.next("Frames:")?;
        let count_tok = if tok.eq_ignore_ascii_case("Frames:") {
            self.next("the frame count after Frames:")?.1
        } else if let Some(count) = strip_prefix_ignore_case(tok, "Frames:") {
            count
        } else if tok.eq_ignore_ascii_case("Frames") {
            match self.next("Frames:")? {
                (_, ":") => self.next("the frame count after Frames:")?.1,
                (l, t) => {
                    return Err(
                        self.err(l, format!("expected ':' after Frames, found '{}'", show(t)))
                    );
                }
            }
        } else {
            return Err(self.err(
                line,
                format!("expected 'Frames:' after MOTION, found '{}'", show(tok)),
            ));
        };
        count_tok.parse().map_err(|_| {
            self.err(
                self.lex.line,
                format!(
                    "Frames: '{}' is not a whole number of frames",
                    show(count_tok)
                ),
            )
        })
    }

    /// `Frame Time: t` (also `Frame Time:t`): the frame time, seconds (> 0), and the line
    /// it ends on (nothing else may follow on it).
    fn frame_time(&mut self) -> Result<(f64, usize), FormatError> {
        let (line, tok) = self.next("Frame Time:")?;
        if !tok.eq_ignore_ascii_case("Frame") {
            return Err(self.err(
                line,
                format!(
                    "expected 'Frame Time:' after Frames:, found '{}'",
                    show(tok)
                ),
            ));
        }
        let (line, tok) = self.next("Frame Time:")?;
        let time_tok = if tok.eq_ignore_ascii_case("Time:") {
            None
        } else if let Some(t) = strip_prefix_ignore_case(tok, "Time:") {
            Some(t)
        } else {
            return Err(self.err(
                line,
                format!("expected 'Frame Time:', found 'Frame {}'", show(tok)),
            ));
        };
        let frame_time_s = match time_tok {
            Some(t) => parse_number(t).ok_or_else(|| {
                self.err(
                    line,
                    format!("Frame Time: '{}' is not a finite number", show(t)),
                )
            })?,
            None => self.number("Frame Time:")?,
        };
        let time_line = self.lex.line;
        if frame_time_s <= 0.0 {
            return Err(self.err(
                time_line,
                format!(
                    "Frame Time: {} s is not a positive duration",
                    super::number_text(frame_time_s)
                ),
            ));
        }
        if frame_time_s < 1.0 / super::MAX_RATE_HZ {
            return Err(self.err(
                time_line,
                format!(
                    "Frame Time: {} s is {} frames a second; expected at most {} (a Frame Time of at least {} s)",
                    super::number_text(frame_time_s),
                    super::number_text(1.0 / frame_time_s),
                    super::MAX_RATE_HZ,
                    1.0 / super::MAX_RATE_HZ
                ),
            ));
        }
        if !self.lex.line_is_done() {
            return Err(self.err(
                time_line,
                "unexpected text after Frame Time: (frame rows start on the next line)",
            ));
        }
        Ok((frame_time_s, time_line))
    }

    /// The frame rows after the frame time (at `time_line`): one frame per line,
    /// `channel_count` values each, exactly `declared` rows; the values, row after row.
    fn motion(
        self,
        declared: usize,
        channel_count: usize,
        time_line: usize,
    ) -> Result<Vec<f64>, FormatError> {
        let label = self.label;
        // Every value takes at least two bytes: never reserve more than the text can hold.
        let capacity = declared
            .saturating_mul(channel_count)
            .min(self.text_len / 2);
        let mut motion = Vec::with_capacity(capacity);
        let mut rows = 0usize;
        let mut last_line = time_line;
        for (line, text) in self.lex.remaining_lines() {
            if text.trim_ascii().is_empty() {
                continue;
            }
            last_line = line;
            if rows == declared {
                return Err(FormatError::parse(
                    label,
                    line,
                    format!("more frame rows than 'Frames: {declared}' declares"),
                ));
            }
            let start = motion.len();
            for tok in text.split_ascii_whitespace() {
                if motion.len() - start == channel_count {
                    let n = text.split_ascii_whitespace().count();
                    return Err(FormatError::parse(
                        label,
                        line,
                        format!(
                            "frame {} has {n} values, expected {channel_count} (one per channel of the hierarchy)",
                            rows + 1
                        ),
                    ));
                }
                let v = parse_number(tok).ok_or_else(|| {
                    FormatError::parse(
                        label,
                        line,
                        format!(
                            "frame {}, value {}: '{}' is not a finite number",
                            rows + 1,
                            motion.len() - start + 1,
                            show(tok)
                        ),
                    )
                })?;
                motion.push(v);
            }
            let got = motion.len() - start;
            if got != channel_count {
                return Err(FormatError::parse(
                    label,
                    line,
                    format!(
                        "frame {} has {got} values, expected {channel_count} (one per channel of the hierarchy)",
                        rows + 1
                    ),
                ));
            }
            rows += 1;
        }
        if rows != declared {
            return Err(FormatError::parse(
                label,
                last_line,
                format!(
                    "'Frames: {declared}' declares {declared} frames, but the file has {rows} frame rows"
                ),
            ));
        }
        Ok(motion)
    }

    /// Parses a ROOT or JOINT (its keyword already read at `line`) and everything inside
    /// its braces, iteratively (no recursion: any nesting depth is safe).
    fn joint(
        &mut self,
        line: usize,
        parent: Option<usize>,
        joints: &mut Vec<BvhJoint>,
        channel_count: &mut usize,
    ) -> Result<(), FormatError> {
        // Stack of open joints: (index, has OFFSET, has CHANNELS).
        let mut open: Vec<(usize, bool, bool)> = Vec::new();
        self.open_joint(line, parent, false, joints, &mut open)?;
        while let Some(&(current, has_offset, has_channels)) = open.last() {
            let (line, tok) = self.next("'}' closing a joint")?;
            if tok == "}" {
                if !has_offset {
                    return Err(self.err(
                        joints[current].line,
                        format!("joint '{}' has no OFFSET", show(&joints[current].name)),
                    ));
                }
                open.pop();
            } else if tok.eq_ignore_ascii_case("OFFSET") {
                if has_offset {
                    return Err(self.err(
                        line,
                        format!("second OFFSET in joint '{}'", show(&joints[current].name)),
                    ));
                }
                let x = self.number("OFFSET x")?;
                let y = self.number("OFFSET y")?;
                let z = self.number("OFFSET z")?;
                joints[current].offset = DVec3::new(x, y, z);
                if let Some(top) = open.last_mut() {
                    top.1 = true;
                }
            } else if tok.eq_ignore_ascii_case("CHANNELS") {
                if joints[current].is_end_site {
                    return Err(self.err(line, "an End Site has no CHANNELS"));
                }
                if has_channels {
                    return Err(self.err(
                        line,
                        format!("second CHANNELS in joint '{}'", show(&joints[current].name)),
                    ));
                }
                let (l, count_tok) = self.next("the channel count after CHANNELS")?;
                let count: usize = count_tok.parse().map_err(|_| {
                    self.err(
                        l,
                        format!(
                            "CHANNELS: '{}' is not a whole number of channels",
                            show(count_tok)
                        ),
                    )
                })?;
                let mut channels = Vec::with_capacity(count.min(64));
                while channels.len() < count {
                    let (l, name) = self.next("a channel name")?;
                    let Some(ch) = Channel::from_name(name) else {
                        return Err(self.err(
                            l,
                            format!(
                                "CHANNELS {count} lists {} channel names, then '{}', which is not a channel (expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)",
                                channels.len(),
                                show(name)
                            ),
                        ));
                    };
                    channels.push(ch);
                }
                joints[current].first_channel = *channel_count;
                *channel_count = channel_count
                    .checked_add(count)
                    .ok_or_else(|| self.err(l, "too many channels"))?;
                joints[current].channels = channels;
                if let Some(top) = open.last_mut() {
                    top.2 = true;
                }
            } else if tok.eq_ignore_ascii_case("JOINT") {
                if joints[current].is_end_site {
                    return Err(self.err(line, "an End Site cannot have child joints"));
                }
                self.open_joint(line, Some(current), false, joints, &mut open)?;
            } else if tok.eq_ignore_ascii_case("End") {
                if joints[current].is_end_site {
                    return Err(self.err(line, "an End Site cannot have child joints"));
                }
                match self.next("'Site' after End")? {
                    (_, s) if s.eq_ignore_ascii_case("Site") => {}
                    (l, s) => {
                        return Err(
                            self.err(l, format!("expected 'End Site', found 'End {}'", show(s)))
                        );
                    }
                }
                self.open_joint(line, Some(current), true, joints, &mut open)?;
            } else {
                return Err(self.err(
                    line,
                    format!(
                        "in joint '{}': expected OFFSET, CHANNELS, JOINT, End Site or '}}', found '{}'",
                        show(&joints[current].name),
                        show(tok)
                    ),
                ));
            }
        }
        Ok(())
    }

    fn open_joint(
        &mut self,
        line: usize,
        parent: Option<usize>,
        end_site: bool,
        joints: &mut Vec<BvhJoint>,
        open: &mut Vec<(usize, bool, bool)>,
    ) -> Result<(), FormatError> {
        if joints.len() >= MAX_JOINTS {
            return Err(self.err(
                line,
                format!(
                    "more than {MAX_JOINTS} joints and End Sites; expected a skeleton (people have tens of joints)"
                ),
            ));
        }
        let name = if end_site {
            let base = parent.map(|p| joints[p].name.clone()).unwrap_or_default();
            // The k-th End Site of a joint is `{base}_End{k}` (the first `{base}_End`),
            // unless the file has a joint of that name: then the next free number.
            let earlier = joints
                .iter()
                .filter(|j| j.is_end_site && j.parent == parent)
                .count();
            let mut k = earlier + 1;
            let mut name = if k == 1 {
                format!("{base}_End")
            } else {
                format!("{base}_End{k}")
            };
            while joints.iter().any(|j| j.name == name) {
                k += 1;
                name = format!("{base}_End{k}");
            }
            name
        } else {
            let name = self.lex.name();
            if name.is_empty() {
                return Err(self.err(line, "a ROOT or JOINT needs a name"));
            }
            name.to_string()
        };
        match self.next("'{' opening a joint")? {
            (_, "{") => {}
            (l, t) => {
                return Err(self.err(
                    l,
                    format!(
                        "expected '{{' after joint '{}', found '{}'",
                        show(&name),
                        show(t)
                    ),
                ));
            }
        }
        joints.push(BvhJoint {
            name,
            parent,
            offset: DVec3::ZERO,
            channels: Vec::new(),
            first_channel: 0,
            is_end_site: end_site,
            line,
        });
        open.push((joints.len() - 1, false, false));
        Ok(())
    }
}

/// `tok` without `prefix` (compared ignoring ASCII case), when it starts with it and has
/// more after it.
fn strip_prefix_ignore_case<'t>(tok: &'t str, prefix: &str) -> Option<&'t str> {
    let head = tok.get(..prefix.len())?;
    let rest = tok.get(prefix.len()..)?;
    (head.eq_ignore_ascii_case(prefix) && !rest.is_empty()).then_some(rest)
}

/// A finite decimal number (`-0`, exponents and a leading `+` accepted; `nan`, `inf`
/// rejected).
fn parse_number(tok: &str) -> Option<f64> {
    tok.parse::<f64>().ok().filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::KinectJoint;

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    /// Root with ZXY rotation at (1, 2, 3); a 6-channel child (XYZ rotation, position
    /// channels that move it); a 3-channel grandchild; an End Site.
    const SMALL: &str = "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 0 0 0\r\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n\tJOINT Knee\r\n\t{\r\n\t\tOFFSET 0 -1 0\r\n\t\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\r\n\t\tJOINT Foot\r\n\t\t{\r\n\t\t\tOFFSET 0 0 1\r\n\t\t\tCHANNELS 3 Yrotation Xrotation Zrotation\r\n\t\t\tEnd Site\r\n\t\t\t{\r\n\t\t\t\tOFFSET 2 0 0\r\n\t\t\t}\r\n\t\t}\r\n\t}\r\n}\r\nMOTION\r\nFrames: 2\r\nFrame Time: 0.04\r\n0 0 0 0 0 0 0 -1 0 0 0 0 0 0 0\r\n1 2 3 90 -0 0 0 -2 0 90 0 0 90 0 1e1\r\n";

    #[test]
    fn hierarchy_channels_and_end_sites_are_read() {
        let f = BvhFile::parse(SMALL, "small.bvh").unwrap();
        let names: Vec<_> = f.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["Hips", "Knee", "Foot", "Foot_End"]);
        assert_eq!(f.channel_count, 15);
        assert_eq!(f.frame_count(), 2);
        assert_eq!(f.joints[2].first_channel, 12);
        assert_eq!(
            f.joints[2].channels,
            [Channel::Yrotation, Channel::Xrotation, Channel::Zrotation]
        );
        assert!(f.joints[3].is_end_site && f.joints[3].channels.is_empty());
        assert_eq!(f.joints[3].parent, Some(2));
        assert!((f.rate_hz() - 25.0).abs() < 1e-9);
        assert_eq!(f.frame(1)[14], 10.0);
    }

    #[test]
    fn forward_kinematics_matches_hand_computed_positions() {
        let f = BvhFile::parse(SMALL, "small.bvh").unwrap();
        let mut p = [DVec3::ZERO; 4];
        let mut r = [DQuat::IDENTITY; 4];
        f.pose(0, &mut p, &mut r);
        assert!(close(p[0], DVec3::ZERO));
        assert!(close(p[1], DVec3::new(0.0, -1.0, 0.0)));
        assert!(close(p[2], DVec3::new(0.0, -1.0, 1.0)));
        assert!(close(p[3], DVec3::new(2.0, -1.0, 1.0)));

        // Frame 2. Hips at (1,2,3), R0 = Rz(90)·Rx(-0)·Ry(0): x->y, y->-x.
        // Knee: t = (0,-2,0) from its position channels, world = (1,2,3) + Rz90·(0,-2,0)
        //   = (1,2,3) + (2,0,0) = (3,2,3). R1 = R0 · Rx(90) (Xrotation first).
        // Foot: t = (0,0,1); R1·(0,0,1) = Rz90·Rx90·z = Rz90·(0,-1,0) = (1,0,0) -> (4,2,3).
        //   R2 = R1 · Ry(90) · Rx(0) · Rz(10).
        // End: t = (2,0,0); Rz10·x = (cos10, sin10, 0); Ry90·that = (0, sin10, -cos10);
        //   Rx90·that = (0, cos10, sin10); Rz90·that = (-cos10, 0, sin10).
        f.pose(1, &mut p, &mut r);
        assert!(close(p[0], DVec3::new(1.0, 2.0, 3.0)));
        assert!(close(p[1], DVec3::new(3.0, 2.0, 3.0)), "{}", p[1]);
        assert!(close(p[2], DVec3::new(4.0, 2.0, 3.0)), "{}", p[2]);
        let (s, c) = 10f64.to_radians().sin_cos();
        assert!(
            close(p[3], DVec3::new(4.0 - 2.0 * c, 2.0, 3.0 + 2.0 * s)),
            "{}",
            p[3]
        );
    }

    #[test]
    fn clip_has_times_unit_and_tracked_joints() {
        let opts = ReadOptions {
            bvh_unit_m: Some(0.5),
            joint_map: None,
        };
        let (clip, report) = parse(SMALL, "small.bvh", &opts).unwrap();
        assert_eq!(clip.frames.len(), 2);
        assert_eq!(clip.frames[1].time_us, 40_000);
        assert_eq!(clip.frames[1].seq, 1);
        assert_eq!(clip.skeleton.kind(), SkeletonKind::Bvh);
        assert_eq!(clip.skeleton.name(), "Hips");
        let j = clip.frames[1].bodies[0].joints[1];
        assert!(close(j.position, DVec3::new(1.5, 1.0, 1.5)));
        assert_eq!(j, Joint::tracked(j.position));
        // No map fits: a warning says so; the unit was given, so no guess.
        assert_eq!(report.warnings.len(), 1, "{:?}", report.warnings);
        assert!(report.warnings[0].contains("no shipped joint map"));
    }

    #[test]
    fn unit_guess_picks_the_scale_that_makes_a_person() {
        let make = |height: f64| {
            format!(
                "HIERARCHY\nROOT Hips\n{{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\nJOINT Head\n{{\nOFFSET 0 {height} 0\nEnd Site\n{{\nOFFSET 0 0 0\n}}\n}}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n"
            )
        };
        for (height, unit) in [
            (1.75, 1.0),
            (172.0, 0.01),
            (67.0, 0.0254),
            (30.0, 0.0254 / 0.45),
            (1700.0, 0.001),
        ] {
            let f = BvhFile::parse(&make(height), "u.bvh").unwrap();
            assert_eq!(guess_unit_m(&f).0, unit, "height {height}");
        }
    }

    #[test]
    fn several_roots_and_glued_braces_are_handled() {
        let text = "HIERARCHY\nROOT A{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\nROOT B {OFFSET 1 0 0 CHANNELS 1 Yrotation\nEnd Site{OFFSET 0 1 0}}\nMOTION\nFrames:\t1\nFrame Time:\t0.5\n\t5\t6\t7\t90\n";
        let f = BvhFile::parse(text, "two.bvh").unwrap();
        assert_eq!(f.joints.len(), 3);
        assert_eq!(f.joints[1].parent, None);
        let mut p = [DVec3::ZERO; 3];
        let mut r = [DQuat::IDENTITY; 3];
        f.pose(0, &mut p, &mut r);
        assert!(close(p[0], DVec3::new(5.0, 6.0, 7.0)));
        assert!(close(p[2], DVec3::new(1.0, 1.0, 0.0)));
    }

    #[test]
    fn the_bandai_map_is_detected_on_a_bandai_hierarchy() {
        let path = crate::testdata::fixtures().join("bandai-namco/dataset-1_bow_normal_001.bvh");
        let (clip, report) = read_file(&path, &ReadOptions::default()).unwrap();
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);
        let s = &clip.skeleton;
        assert_eq!(s.len(), 27);
        assert_eq!(s.kinect_index(KinectJoint::Neck), s.index_of("Head"));
        // End Sites are not mapped (their length differs between neutral and styled clips).
        assert_eq!(s.kinect_index(KinectJoint::Head), None);
        assert_eq!(s.kinect_index(KinectJoint::SpineBase), s.index_of("Hips"));
        let hips = clip.frames[0].bodies[0].joints[s.index_of("Hips").unwrap()].position;
        assert!((hips.y - 0.939915).abs() < 1e-9, "{hips}");
    }
}
