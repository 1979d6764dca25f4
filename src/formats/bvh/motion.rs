//! A parsed BVH file read and turned into motion: world positions in metres by forward
//! kinematics, a moodcast clip.

use super::*;

impl BvhFile {
    /// Reads and parses a BVH file.
    pub fn read(path: &Path) -> Result<BvhFile, FormatError> {
        let label = path.display().to_string();
        let text = read_text(path)?;
        BvhFile::parse(&text, &label)
    }

    /// Parses BVH text; `label` (a path) names the file in errors.
    pub fn parse(text: &str, label: &str) -> Result<BvhFile, FormatError> {
        Parser {
            lex: Lexer::new(text.strip_prefix('\u{feff}').unwrap_or(text)),
            label,
            text_len: text.len(),
        }
        .file()
    }

    /// Number of frames in the motion table.
    pub fn frame_count(&self) -> usize {
        self.motion
            .len()
            .checked_div(self.channel_count)
            .unwrap_or(0)
    }

    /// Frame rate, Hz (1 / `Frame Time:`).
    pub fn rate_hz(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// The motion values of frame `i` (empty when out of range).
    pub fn frame(&self, i: usize) -> &[f64] {
        let start = i.saturating_mul(self.channel_count);
        self.motion
            .get(start..start.saturating_add(self.channel_count))
            .unwrap_or(&[])
    }

    /// The name of the first ROOT.
    pub fn root_name(&self) -> &str {
        self.joints.first().map(|j| j.name.as_str()).unwrap_or("")
    }

    /// Local translation (file units) and rotation of `joint` given one frame's values.
    pub fn local_transform(&self, joint: &BvhJoint, values: &[f64]) -> (DVec3, DQuat) {
        let mut t = joint.offset;
        let mut r = DQuat::IDENTITY;
        for (k, ch) in joint.channels.iter().enumerate() {
            let v = values.get(joint.first_channel + k).copied().unwrap_or(0.0);
            match ch {
                Channel::Xposition => t.x = v,
                Channel::Yposition => t.y = v,
                Channel::Zposition => t.z = v,
                Channel::Xrotation => r *= DQuat::from_rotation_x(v.to_radians()),
                Channel::Yrotation => r *= DQuat::from_rotation_y(v.to_radians()),
                Channel::Zrotation => r *= DQuat::from_rotation_z(v.to_radians()),
            }
        }
        (t, r)
    }

    /// Forward kinematics of frame `frame`: world positions (file units) and rotations of
    /// every joint, written into the caller's slices (each at least `joints.len()` long;
    /// extra entries are left alone). Allocates nothing. An out-of-range frame gives the
    /// pose with all channels zero.
    pub fn pose(&self, frame: usize, positions: &mut [DVec3], rotations: &mut [DQuat]) {
        let values = self.frame(frame);
        for (i, joint) in self.joints.iter().enumerate() {
            if i >= positions.len() || i >= rotations.len() {
                return;
            }
            let (t, r) = self.local_transform(joint, values);
            match joint.parent {
                Some(p) if p < i => {
                    positions[i] = positions[p] + rotations[p] * t;
                    rotations[i] = (rotations[p] * r).normalize();
                }
                _ => {
                    positions[i] = t;
                    rotations[i] = r;
                }
            }
        }
    }

    /// The rest pose: world positions (file units) from the offsets alone.
    pub fn rest_pose(&self, positions: &mut [DVec3]) {
        for (i, joint) in self.joints.iter().enumerate() {
            if i >= positions.len() {
                return;
            }
            positions[i] = match joint.parent {
                Some(p) if p < i => positions[p] + joint.offset,
                _ => joint.offset,
            };
        }
    }

    /// The hierarchy as a skeleton (kind `Bvh`, named after the first ROOT), without a
    /// Kinect map.
    pub fn skeleton(&self, label: &str) -> Result<Skeleton, FormatError> {
        let joints = self
            .joints
            .iter()
            .map(|j| JointInfo {
                name: j.name.clone(),
                parent: j.parent,
                kinect: None,
            })
            .collect();
        Skeleton::new(SkeletonKind::Bvh, self.root_name(), joints)
            .map_err(|e| FormatError::invalid(label, format!("BVH hierarchy: {e}")))
    }

    /// World positions in metres for every frame, as a clip (one body, id 0, every joint
    /// tracked). The skeleton carries the joint map of `options` or the detected shipped
    /// map; the unit comes from `options`, else the map, else [`guess_unit_m`].
    pub fn to_clip(
        &self,
        label: &str,
        options: &ReadOptions,
    ) -> Result<(Clip, ReadReport), FormatError> {
        let mut report = ReadReport::default();
        let bare = self.skeleton(label)?;
        let map = match &options.joint_map {
            Some(m) => Some(m.clone()),
            None => JointMap::detect(&bare),
        };
        let skeleton = match &map {
            Some(m) => m
                .apply(&bare)
                .map_err(|e| FormatError::invalid(label, e.to_string()))?,
            None => {
                report.warn(format!(
                    "{label}: no shipped joint map fits skeleton '{}' ({} joints): Kinect-joint lookups (body frame, styles) will not work; give a joint map",
                    bare.name(),
                    bare.len()
                ));
                bare
            }
        };
        let unit_m = match (options.bvh_unit_m, map.as_ref().and_then(|m| m.unit_m)) {
            (Some(u), _) | (None, Some(u)) => {
                if !(u.is_finite() && u > 0.0) {
                    return Err(FormatError::invalid(
                        label,
                        format!("BVH unit {u} m is not a positive length"),
                    ));
                }
                u
            }
            (None, None) => {
                let (u, name) = guess_unit_m(self);
                report.warn(format!(
                    "{label}: no unit given and the joint map has none: guessed {name} ({u} m per unit) from the figure's size; set the BVH unit to override"
                ));
                u
            }
        };

        let n = self.joints.len();
        let mut positions = vec![DVec3::ZERO; n];
        let mut rotations = vec![DQuat::IDENTITY; n];
        let frames = (0..self.frame_count())
            .map(|i| {
                self.pose(i, &mut positions, &mut rotations);
                Frame {
                    time_us: (i as f64 * self.frame_time_s * 1e6).round() as i64,
                    seq: i as u64,
                    bodies: vec![Body {
                        id: 0,
                        joints: positions
                            .iter()
                            .map(|p| Joint::tracked(*p * unit_m))
                            .collect(),
                    }],
                    captured: None,
                    style: StyleTag::default(),
                }
            })
            .collect();
        Ok((
            Clip {
                skeleton: Arc::new(skeleton),
                frames,
                rate_hz: self.rate_hz(),
                source: label.to_string(),
            },
            report,
        ))
    }
}
