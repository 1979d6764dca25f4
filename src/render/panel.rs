//! A [`Panel`]: one clip as shown in a preview, with its title (usually the file name)
//! and its style line (emotion and intensity).

use crate::skeleton::{Clip, StyleTag};
use std::path::Path;

/// One clip in a preview.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// The clip drawn.
    pub clip: &'a Clip,
    /// First header line(s): usually the file name.
    pub title: String,
    /// Overrides the style line. Without it the style line comes from the frames'
    /// [`StyleTag`]s ("angry 1.0"), or reads "unstyled" when no frame carries one.
    pub label: Option<String>,
}

/// What the style line of an untagged clip reads.
pub const UNSTYLED: &str = "unstyled";

fn tag_text(tag: &StyleTag) -> Option<String> {
    tag.emotion
        .as_ref()
        .map(|e| format!("{e} {:.1}", tag.intensity))
}

impl<'a> Panel<'a> {
    /// A panel titled with the file name of `clip.source` (the whole source when it is
    /// not a path, e.g. "kinect").
    pub fn new(clip: &'a Clip) -> Panel<'a> {
        let title = Path::new(&clip.source)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| clip.source.clone());
        Panel {
            clip,
            title,
            label: None,
        }
    }

    /// The same panel with a fixed style line.
    pub fn with_label(mut self, label: impl Into<String>) -> Panel<'a> {
        self.label = Some(label.into());
        self
    }

    /// True when some frame carries an emotion.
    pub fn has_style_tags(&self) -> bool {
        self.clip.frames.iter().any(|f| f.style.emotion.is_some())
    }

    /// The style line while frame `index` is shown: the label, else that frame's tag
    /// ("angry 1.0", or "neutral" for a pass-through frame of a tagged clip), else
    /// [`UNSTYLED`].
    pub fn style_at(&self, index: usize) -> String {
        self.style_line(index, self.has_style_tags())
    }

    /// [`Panel::style_at`] with [`Panel::has_style_tags`] already known.
    pub(crate) fn style_line(&self, index: usize, tagged: bool) -> String {
        if let Some(l) = &self.label {
            return l.clone();
        }
        if !tagged {
            return UNSTYLED.to_string();
        }
        self.clip
            .frames
            .get(index)
            .and_then(|f| tag_text(&f.style))
            .unwrap_or_else(|| "neutral".to_string())
    }

    /// The style line for the whole clip: the label, else the one tag every tagged frame
    /// carries ("angry 1.0"), a range when the intensity varies ("angry 0.5-1.0"), the
    /// emotions joined with `/` when they vary, else [`UNSTYLED`].
    pub fn style_summary(&self) -> String {
        if let Some(l) = &self.label {
            return l.clone();
        }
        let mut emotions: Vec<&str> = Vec::new();
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for f in &self.clip.frames {
            if let Some(e) = &f.style.emotion {
                if !emotions.contains(&e.as_ref()) {
                    emotions.push(e);
                }
                lo = lo.min(f.style.intensity);
                hi = hi.max(f.style.intensity);
            }
        }
        match emotions.len() {
            0 => UNSTYLED.to_string(),
            1 if (hi - lo) < 0.05 => format!("{} {lo:.1}", emotions[0]),
            1 => format!("{} {lo:.1}-{hi:.1}", emotions[0]),
            _ => emotions.join("/"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Frame, Skeleton};
    use std::sync::Arc;

    #[test]
    fn labels_come_from_tags_or_the_override() {
        let mut clip = Clip {
            skeleton: Skeleton::kinect_v2_arc(),
            frames: vec![Frame::default(), Frame::default()],
            rate_hz: 30.0,
            source: "/tmp/some dir/walk.bvh".into(),
        };
        let p = Panel::new(&clip);
        assert_eq!(p.title, "walk.bvh");
        assert_eq!(p.style_at(0), UNSTYLED);
        assert_eq!(p.style_summary(), UNSTYLED);
        assert_eq!(
            p.clone().with_label("angry (reference)").style_at(1),
            "angry (reference)"
        );
        clip.frames[1].style = StyleTag {
            emotion: Some(Arc::from("angry")),
            intensity: 1.0,
            fading: None,
        };
        let p = Panel::new(&clip);
        assert_eq!(p.style_at(0), "neutral");
        assert_eq!(p.style_at(1), "angry 1.0");
        assert_eq!(p.style_summary(), "angry 1.0");
        clip.frames[0].style = StyleTag {
            emotion: Some(Arc::from("angry")),
            intensity: 0.5,
            fading: None,
        };
        assert_eq!(Panel::new(&clip).style_summary(), "angry 0.5-1.0");
        let k = Clip {
            source: "kinect".into(),
            ..clip.clone()
        };
        assert_eq!(Panel::new(&k).title, "kinect");
    }
}
