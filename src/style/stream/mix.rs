//! The style in effect while streaming, and its cross-fades.
//!
//! What the stage applies is a weighted sum of prepared styles, `Σ a_M·(style M)`, where
//! the coefficient `a_M` is that style's intensity. Steady, that is one style at the
//! commanded intensity α (or nothing: neutral, or bypassed). A change of emotion,
//! intensity or bypass starts a linear cross-fade over `crossfade_s` from whatever mixture
//! is in effect at that instant to the new target, so a change during a cross-fade
//! continues smoothly from where it was. The spectral change is linear in the
//! coefficients before the clamp at 0, so the output moves by at most
//! `dt/crossfade_s` of the difference between the two styles' effects per frame: no
//! jump. At most [`MAX_TERMS`] styles are mixed; beyond that the weakest is dropped.

use crate::style::stream::library::PreparedStyle;
use std::sync::Arc;

/// The most styles mixed at once during cross-fades.
pub const MAX_TERMS: usize = 4;

/// One style of the mixture and its coefficient (its intensity now).
#[derive(Debug, Clone)]
pub struct Term {
    pub style: Arc<PreparedStyle>,
    pub coef: f64,
}

/// The mixture of styles in effect, and the cross-fade towards the commanded target.
#[derive(Debug, Clone)]
pub struct StyleMix {
    from: Vec<Term>,
    current: Vec<Term>,
    target: Option<Arc<PreparedStyle>>,
    alpha: f64,
    bypass: bool,
    progress: f64,
    crossfade_s: f64,
}

fn add_term(terms: &mut Vec<Term>, style: &Arc<PreparedStyle>, coef: f64) {
    if coef <= 0.0 {
        return;
    }
    if let Some(t) = terms.iter_mut().find(|t| Arc::ptr_eq(&t.style, style)) {
        t.coef += coef;
        return;
    }
    if terms.len() == MAX_TERMS {
        // Keep the strongest: drop the weakest if the new one is stronger.
        let (i, weakest) = terms
            .iter()
            .enumerate()
            .map(|(i, t)| (i, t.coef))
            .fold((0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a });
        if weakest >= coef {
            return;
        }
        terms.swap_remove(i);
    }
    terms.push(Term {
        style: style.clone(),
        coef,
    });
}

impl StyleMix {
    /// Starts settled on `style` at intensity `alpha` (no fade at the start).
    pub fn new(style: Option<Arc<PreparedStyle>>, alpha: f64, crossfade_s: f64) -> StyleMix {
        let mut m = StyleMix {
            from: Vec::with_capacity(MAX_TERMS + 1),
            current: Vec::with_capacity(MAX_TERMS + 1),
            target: style,
            alpha: sanitize_alpha(alpha).unwrap_or(0.0),
            bypass: false,
            progress: 1.0,
            crossfade_s: crossfade_s.max(0.0),
        };
        m.recompute();
        m
    }

    /// The intensity the target is applied with (0 when bypassed).
    pub fn target_coef(&self) -> f64 {
        if self.bypass { 0.0 } else { self.alpha }
    }

    /// The commanded style.
    pub fn target(&self) -> Option<&Arc<PreparedStyle>> {
        self.target.as_ref()
    }

    /// The commanded intensity (kept while bypassed).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// True while a cross-fade is in progress.
    pub fn fading(&self) -> bool {
        self.progress < 1.0
    }

    fn start_fade(&mut self) {
        self.from.clear();
        for t in &self.current {
            add_term(&mut self.from, &t.style, t.coef);
        }
        self.progress = if self.crossfade_s > 0.0 { 0.0 } else { 1.0 };
        self.recompute();
    }

    /// Switches to `style` (`None`: neutral), cross-faded.
    pub fn set_style(&mut self, style: Option<Arc<PreparedStyle>>) {
        let same = match (&self.target, &style) {
            (Some(a), Some(b)) => Arc::ptr_eq(a, b),
            (None, None) => true,
            _ => false,
        };
        if !same {
            self.target = style;
            self.start_fade();
        }
    }

    /// Sets the intensity (clamped to 0..=2; NaN is ignored), cross-faded.
    pub fn set_intensity(&mut self, alpha: f64) {
        if let Some(a) = sanitize_alpha(alpha)
            && a != self.alpha
        {
            self.alpha = a;
            self.start_fade();
        }
    }

    /// Bypasses the style (fades to the input) or applies it again, cross-faded.
    pub fn set_bypass(&mut self, bypass: bool) {
        if bypass != self.bypass {
            self.bypass = bypass;
            self.start_fade();
        }
    }

    /// Advances the cross-fade by `dt_s` seconds; true when the mixture changed.
    pub fn advance(&mut self, dt_s: f64) -> bool {
        if self.progress >= 1.0 {
            return false;
        }
        let step = if self.crossfade_s > 0.0 && dt_s.is_finite() {
            dt_s.max(0.0) / self.crossfade_s
        } else {
            1.0
        };
        self.progress = (self.progress + step).min(1.0);
        self.recompute();
        true
    }

    fn recompute(&mut self) {
        let w = self.progress;
        self.current.clear();
        if w < 1.0 {
            for i in 0..self.from.len() {
                let (style, coef) = (self.from[i].style.clone(), self.from[i].coef);
                add_term(&mut self.current, &style, (1.0 - w) * coef);
            }
        } else {
            self.from.clear();
        }
        let coef = w * self.target_coef();
        if let Some(t) = self.target.clone() {
            add_term(&mut self.current, &t, coef);
        }
    }

    /// The styles in effect and their coefficients.
    pub fn terms(&self) -> &[Term] {
        &self.current
    }

    /// The frame's style tag: the strongest style in effect and its coefficient, or
    /// `(None, 0)` when nothing is applied. Allocates nothing.
    pub fn tag(&self) -> (Option<Arc<str>>, f32) {
        match strongest(&self.current) {
            Some(t) => (Some(t.style.name.clone()), t.coef as f32),
            None => (None, 0.0),
        }
    }
}

impl StyleMix {
    /// During a cross-fade, the second-strongest style in effect and its coefficient
    /// (the frame tag's `fading`); `None` with one style or none. Allocates nothing.
    pub fn fading_tag(&self) -> Option<(Arc<str>, f32)> {
        let first = strongest(&self.current)?;
        let others = self
            .current
            .iter()
            .filter(|t| !Arc::ptr_eq(&t.style, &first.style) && t.coef > 0.0);
        strongest_by(others, |t| t.coef).map(|t| (t.style.name.clone(), t.coef as f32))
    }
}

/// The term with the largest coefficient (the first of equals), if any.
pub fn strongest(terms: &[Term]) -> Option<&Term> {
    strongest_by(terms, |t| t.coef)
}

/// The item with the largest `coef` (the first of equals), if any. Allocates nothing.
pub fn strongest_by<'a, T>(
    items: impl IntoIterator<Item = &'a T>,
    coef: impl Fn(&T) -> f64,
) -> Option<&'a T> {
    items.into_iter().fold(None, |best, t| match best {
        Some(b) if coef(b) >= coef(t) => Some(b),
        _ => Some(t),
    })
}

fn sanitize_alpha(alpha: f64) -> Option<f64> {
    alpha.is_finite().then(|| alpha.clamp(0.0, 2.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::analysis::classes::BodyClass;
    use crate::style::stream::library::ClassTable;

    fn style(name: &str) -> Arc<PreparedStyle> {
        let t = Arc::new(ClassTable {
            class: BodyClass::WholeBody,
            delta: vec![],
            log_ratio: vec![],
            mean_offset_m: vec![],
            dc_magnitude_delta_m: vec![],
        });
        Arc::new(PreparedStyle {
            name: Arc::from(name),
            body_size_m: 1.0,
            classes: [t.clone(), t.clone(), t],
            has_channel: vec![],
            v2: None,
        })
    }

    fn coef(m: &StyleMix, s: &Arc<PreparedStyle>) -> f64 {
        m.terms()
            .iter()
            .filter(|t| Arc::ptr_eq(&t.style, s))
            .map(|t| t.coef)
            .sum()
    }

    #[test]
    fn a_cross_fade_names_the_fading_style_too() {
        let (a, b) = (style("a"), style("b"));
        let mut m = StyleMix::new(Some(a.clone()), 1.0, 1.0);
        assert_eq!(m.fading_tag(), None);
        m.set_style(Some(b.clone()));
        m.advance(0.25);
        let (name, coef) = m.fading_tag().expect("two styles in effect");
        assert_eq!(&*name, "b");
        assert!((coef - 0.25).abs() < 1e-6);
        m.advance(0.5);
        let (name, coef) = m.fading_tag().unwrap();
        assert_eq!((&*name, (coef * 100.0).round()), ("a", 25.0));
        m.advance(1.0);
        assert_eq!(m.fading_tag(), None);
    }

    #[test]
    fn a_switch_fades_linearly_and_settles_on_the_target() {
        let (angry, sad) = (style("angry"), style("sad"));
        let mut m = StyleMix::new(Some(angry.clone()), 1.0, 0.5);
        assert!(!m.fading());
        assert_eq!(coef(&m, &angry), 1.0);
        m.set_style(Some(sad.clone()));
        assert!(m.fading());
        assert!(m.advance(0.125));
        assert!((coef(&m, &angry) - 0.75).abs() < 1e-12);
        assert!((coef(&m, &sad) - 0.25).abs() < 1e-12);
        assert_eq!(m.tag().0.as_deref(), Some("angry"));
        // A change mid-fade continues from the mixture in effect.
        m.set_intensity(2.0);
        assert!((coef(&m, &angry) - 0.75).abs() < 1e-12);
        m.advance(0.25);
        assert!((coef(&m, &angry) - 0.375).abs() < 1e-12);
        assert!((coef(&m, &sad) - (0.125 + 1.0)).abs() < 1e-12);
        m.advance(10.0);
        assert!(!m.fading());
        assert!(!m.advance(0.1));
        assert_eq!(m.terms().len(), 1);
        assert_eq!(coef(&m, &sad), 2.0);
        assert_eq!(m.tag(), (Some(Arc::from("sad")), 2.0));
    }

    #[test]
    fn bypass_and_neutral_fade_out_and_back_keeping_the_intensity() {
        let angry = style("angry");
        let mut m = StyleMix::new(Some(angry.clone()), 1.5, 1.0);
        m.set_bypass(true);
        m.advance(0.5);
        assert!((coef(&m, &angry) - 0.75).abs() < 1e-12);
        m.advance(0.5);
        assert!(m.terms().is_empty());
        assert_eq!(m.tag(), (None, 0.0));
        m.set_intensity(f64::NAN);
        assert_eq!(m.alpha(), 1.5);
        m.set_bypass(false);
        m.advance(2.0);
        assert_eq!(coef(&m, &angry), 1.5);
        m.set_style(None);
        m.advance(2.0);
        assert!(m.terms().is_empty());
        // No cross-fade time: changes apply at once.
        let mut m = StyleMix::new(None, 1.0, 0.0);
        m.set_style(Some(angry.clone()));
        assert_eq!(coef(&m, &angry), 1.0);
        m.set_intensity(5.0);
        assert_eq!(coef(&m, &angry), 2.0);
    }

    #[test]
    fn rapid_switching_keeps_at_most_max_terms() {
        let styles: Vec<_> = (0..8).map(|i| style(&format!("s{i}"))).collect();
        let mut m = StyleMix::new(Some(styles[0].clone()), 1.0, 1.0);
        for s in &styles[1..] {
            m.set_style(Some(s.clone()));
            m.advance(0.1);
            assert!(m.terms().len() <= MAX_TERMS);
        }
        let total: f64 = m.terms().iter().map(|t| t.coef).sum();
        assert!(total <= 1.0 + 1e-12 && total > 0.7, "{total}");
    }
}
