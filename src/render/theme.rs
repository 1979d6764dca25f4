//! The colours of every preview and plot, in one place so that the GIF palette
//! ([`super::gif_writer`]) can be built from them and so that tests can look for them.
//!
//! Body parts: the performer's left side is warm (red arm, orange leg), the right side is
//! cool (blue arm, green leg); trunk dark grey, head purple.

use crate::skeleton::BodyPart;

/// An opaque sRGB colour, 8 bits per channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// This colour mixed with `other`: `t` = 0 gives `self`, 1 gives `other`.
    pub fn mix(self, other: Rgb, t: f32) -> Rgb {
        let t = t.clamp(0.0, 1.0);
        let m = |a: u8, b: u8| (a as f32 + (b as f32 - a as f32) * t).round() as u8;
        Rgb(m(self.0, other.0), m(self.1, other.1), m(self.2, other.2))
    }

    /// The colour as a tiny-skia colour.
    pub fn to_skia(self) -> tiny_skia::Color {
        tiny_skia::Color::from_rgba8(self.0, self.1, self.2, 255)
    }

    /// Squared distance in RGB space (for palette matching).
    pub fn distance2(self, other: Rgb) -> u32 {
        let d = |a: u8, b: u8| (a as i32 - b as i32).unsigned_abs();
        d(self.0, other.0).pow(2) + d(self.1, other.1).pow(2) + d(self.2, other.2).pow(2)
    }
}

/// Page background.
pub const BACKGROUND: Rgb = Rgb(250, 250, 246);
/// Titles, labels, tick labels.
pub const TEXT: Rgb = Rgb(28, 28, 32);
/// Secondary text (counters, view names, notes).
pub const MUTED: Rgb = Rgb(105, 105, 110);
/// The ground line and its distance ticks; plot axes.
pub const GROUND: Rgb = Rgb(130, 130, 130);
/// Plot grid lines and panel separators.
pub const GRID: Rgb = Rgb(222, 222, 218);

/// The colour of a body part's bones and joints.
pub fn part_color(part: BodyPart) -> Rgb {
    match part {
        BodyPart::Trunk => Rgb(70, 70, 82),
        BodyPart::Head => Rgb(128, 64, 170),
        BodyPart::ArmLeft => Rgb(214, 39, 40),
        BodyPart::ArmRight => Rgb(31, 119, 180),
        BodyPart::LegLeft => Rgb(240, 120, 10),
        BodyPart::LegRight => Rgb(44, 160, 44),
    }
}

/// Every body part, in the order of [`part_color`]'s match.
pub const PARTS: [BodyPart; 6] = [
    BodyPart::Trunk,
    BodyPart::Head,
    BodyPart::ArmLeft,
    BodyPart::ArmRight,
    BodyPart::LegLeft,
    BodyPart::LegRight,
];

/// Colours for plot series (one per clip), distinct from each other on white.
pub const SERIES: [Rgb; 8] = [
    Rgb(31, 119, 180),
    Rgb(214, 39, 40),
    Rgb(44, 160, 44),
    Rgb(128, 64, 170),
    Rgb(240, 120, 10),
    Rgb(23, 160, 170),
    Rgb(140, 86, 75),
    Rgb(70, 70, 82),
];

/// The colour of series `i` (cycling).
pub fn series_color(i: usize) -> Rgb {
    SERIES[i % SERIES.len()]
}

/// The colours drawn on a skeleton preview (everything else is a mix of these with the
/// background): background first.
pub fn preview_colors() -> Vec<Rgb> {
    let mut c = vec![BACKGROUND, TEXT, MUTED, GROUND, GRID];
    c.extend(PARTS.iter().map(|&p| part_color(p)));
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn part_colours_are_distinct_and_mix_is_linear() {
        for (i, a) in PARTS.iter().enumerate() {
            for b in &PARTS[i + 1..] {
                assert!(
                    part_color(*a).distance2(part_color(*b)) > 2000,
                    "{a:?} {b:?}"
                );
            }
        }
        assert_eq!(TEXT.mix(BACKGROUND, 0.0), TEXT);
        assert_eq!(TEXT.mix(BACKGROUND, 1.0), BACKGROUND);
        assert_eq!(Rgb(0, 0, 0).mix(Rgb(200, 100, 50), 0.5), Rgb(100, 50, 25));
    }
}
