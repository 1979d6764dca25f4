//! Joint maps: TOML files under `config/joint_maps/` that say which joint of a BVH
//! skeleton is which Kinect v2 joint. The shipped maps are embedded in the binary.

use super::{KinectJoint, Skeleton};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Errors reading or applying a joint map. Messages name the map (file) and line.
#[derive(Debug, thiserror::Error)]
pub enum JointMapError {
    #[error("{source_name}: cannot read: {error}")]
    Io {
        source_name: String,
        error: std::io::Error,
    },
    #[error("{source_name}: {message}")]
    Syntax {
        source_name: String,
        message: String,
    },
    #[error(
        "{source_name}:{line}: '{value}' is not a Kinect v2 joint; expected one of {}",
        kinect_names()
    )]
    UnknownKinectJoint {
        source_name: String,
        line: usize,
        value: String,
    },
    #[error("{source_name}:{line}: Kinect joint '{kinect}' is mapped twice (also from '{other}')")]
    DuplicateKinectJoint {
        source_name: String,
        line: usize,
        kinect: String,
        other: String,
    },
    #[error(
        "joint map '{map}' names joint '{joint}', which skeleton '{skeleton}' does not have; its joints are: {available}"
    )]
    UnknownSkeletonJoint {
        map: String,
        joint: String,
        skeleton: String,
        available: String,
    },
    #[error("no joint map named '{0}'; shipped maps: {1}")]
    UnknownMap(String, String),
}

fn kinect_names() -> String {
    KinectJoint::ALL.map(KinectJoint::name).join(", ")
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointMapFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    unit_m: Option<f64>,
    #[serde(default)]
    also_requires: Vec<String>,
    joints: BTreeMap<String, toml::Spanned<String>>,
}

/// A map from a skeleton's joint names onto Kinect v2 joints.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    /// Short name ("bandai-namco", "cmu").
    pub name: String,
    /// One line on what skeleton this is for.
    pub description: String,
    /// The BVH length unit of the files this map is for, in metres, if known.
    pub unit_m: Option<f64>,
    /// (skeleton joint name, Kinect joint), sorted by joint name.
    pub joints: Vec<(String, KinectJoint)>,
    /// Joints without a Kinect twin that a skeleton must also have for [`JointMap::detect`]
    /// to pick this map (tells two rigs with the same mapped names apart).
    pub also_requires: Vec<String>,
}

/// The maps shipped in `config/joint_maps/`, embedded at build time.
const BUILTIN: &[(&str, &str)] = &[
    (
        "config/joint_maps/bandai-namco.toml",
        include_str!("../../config/joint_maps/bandai-namco.toml"),
    ),
    (
        "config/joint_maps/cmu.toml",
        include_str!("../../config/joint_maps/cmu.toml"),
    ),
    (
        "config/joint_maps/moodcast-bvh.toml",
        include_str!("../../config/joint_maps/moodcast-bvh.toml"),
    ),
];

impl JointMap {
    /// Parses a map from TOML text; `source_name` (a path) is used in error messages.
    pub fn parse(text: &str, source_name: &str) -> Result<JointMap, JointMapError> {
        let file: JointMapFile = toml::from_str(text).map_err(|e| JointMapError::Syntax {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        let line_of = |offset: usize| text[..offset.min(text.len())].matches('\n').count() + 1;
        let mut joints = Vec::with_capacity(file.joints.len());
        let mut seen: BTreeMap<KinectJoint, String> = BTreeMap::new();
        for (name, value) in file.joints {
            let line = line_of(value.span().start);
            let Some(k) = KinectJoint::from_name(value.get_ref()) else {
                return Err(JointMapError::UnknownKinectJoint {
                    source_name: source_name.to_string(),
                    line,
                    value: value.into_inner(),
                });
            };
            if let Some(other) = seen.insert(k, name.clone()) {
                return Err(JointMapError::DuplicateKinectJoint {
                    source_name: source_name.to_string(),
                    line,
                    kinect: k.name().to_string(),
                    other,
                });
            }
            joints.push((name, k));
        }
        Ok(JointMap {
            name: file.name,
            description: file.description,
            unit_m: file.unit_m,
            joints,
            also_requires: file.also_requires,
        })
    }

    /// Reads a map from a TOML file.
    pub fn load(path: &Path) -> Result<JointMap, JointMapError> {
        let source_name = path.display().to_string();
        let text =
            crate::file_limits::read_small_text(path).map_err(|error| JointMapError::Io {
                source_name: source_name.clone(),
                error,
            })?;
        Self::parse(&text, &source_name)
    }

    /// The shipped maps.
    pub fn builtin() -> Vec<JointMap> {
        BUILTIN
            .iter()
            .map(|(path, text)| Self::parse(text, path).expect("shipped joint maps parse"))
            .collect()
    }

    /// A shipped map by name.
    pub fn builtin_named(name: &str) -> Result<JointMap, JointMapError> {
        let all = Self::builtin();
        let names = all.iter().map(|m| m.name.clone()).collect::<Vec<_>>();
        all.into_iter()
            .find(|m| m.name == name)
            .ok_or_else(|| JointMapError::UnknownMap(name.to_string(), names.join(", ")))
    }

    /// A map given as a shipped name or a path to a TOML file.
    pub fn by_name_or_path(s: &str) -> Result<JointMap, JointMapError> {
        if s.ends_with(".toml") || Path::new(s).exists() {
            Self::load(Path::new(s))
        } else {
            Self::builtin_named(s)
        }
    }

    /// The shipped map whose joint names (and `also_requires` names) all occur in
    /// `skeleton`, preferring the one that names the most joints.
    pub fn detect(skeleton: &Skeleton) -> Option<JointMap> {
        Self::builtin()
            .into_iter()
            .filter(|m| {
                m.joints
                    .iter()
                    .map(|(name, _)| name)
                    .chain(&m.also_requires)
                    .all(|name| skeleton.index_of(name).is_some())
            })
            .max_by_key(|m| m.joints.len() + m.also_requires.len())
    }

    /// A copy of `skeleton` whose joints carry this map's Kinect joints (joints the map
    /// does not name carry none). Every joint the map names must exist in the skeleton.
    pub fn apply(&self, skeleton: &Skeleton) -> Result<Skeleton, JointMapError> {
        let mut joints = skeleton.joints().to_vec();
        for j in &mut joints {
            j.kinect = None;
        }
        for (name, k) in &self.joints {
            let Some(i) = skeleton.index_of(name) else {
                return Err(JointMapError::UnknownSkeletonJoint {
                    map: self.name.clone(),
                    joint: name.clone(),
                    skeleton: skeleton.name().to_string(),
                    available: skeleton.joint_names().collect::<Vec<_>>().join(", "),
                });
            };
            joints[i].kinect = Some(*k);
        }
        Ok(Skeleton::new(skeleton.kind(), skeleton.name(), joints)
            .expect("a valid skeleton with a checked map stays valid"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_maps_parse_and_cover_the_body_frame() {
        let maps = JointMap::builtin();
        assert_eq!(maps.len(), 3);
        for m in &maps {
            let has = |k| m.joints.iter().any(|(_, j)| *j == k);
            assert!(
                has(KinectJoint::SpineBase)
                    && has(KinectJoint::HipLeft)
                    && has(KinectJoint::HipRight)
            );
        }
        let cmu = JointMap::builtin_named("cmu").unwrap();
        assert!(
            cmu.joints
                .iter()
                .any(|(n, k)| n == "LThumb" && *k == KinectJoint::ThumbLeft)
        );
    }

    #[test]
    fn an_unknown_kinect_joint_names_file_line_and_the_valid_names() {
        let text = "name = \"x\"\n[joints]\nHips = \"SpineBase\"\nLeftElbow = \"Elbow_L\"\n";
        let e = JointMap::parse(text, "maps/x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("maps/x.toml:4: 'Elbow_L' is not a Kinect v2 joint"),
            "{e}"
        );
        assert!(e.contains("ElbowLeft"), "{e}");
    }

    #[test]
    fn a_joint_the_skeleton_lacks_is_an_error_listing_its_joints() {
        let m = JointMap::builtin_named("cmu").unwrap();
        let e = m.apply(&Skeleton::kinect_v2()).unwrap_err().to_string();
        assert!(e.contains("does not have"), "{e}");
        assert!(e.contains("SpineBase"), "{e}");
        assert!(
            JointMap::builtin_named("nope")
                .unwrap_err()
                .to_string()
                .contains("bandai-namco")
        );
        let dup = "name = \"x\"\n[joints]\nA = \"Head\"\nB = \"Head\"\n";
        assert!(matches!(
            JointMap::parse(dup, "d.toml"),
            Err(JointMapError::DuplicateKinectJoint { line: 4, .. })
        ));
    }
}
