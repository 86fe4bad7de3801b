//! Axis ranges and "nice" tick positions (steps of 1, 2 or 5 times a power of ten).

/// Most ticks one axis gets (also bounds every loop here).
const MAX_TICKS: usize = 50;

/// A closed range `lo..=hi` with `lo < hi`, both finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Low end.
    pub lo: f64,
    /// High end.
    pub hi: f64,
}

impl Range {
    /// The range of `values` (non-finite ones skipped), widened by `pad` of its span on each
    /// side. A single value `v` gets `v +- max(|v| / 10, 1)` before padding; no value gives
    /// `0..=1`. Spans too large for `f64` also give `0..=1`.
    pub fn of(values: impl Iterator<Item = f64>, pad: f64) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if lo > hi {
            return Self { lo: 0.0, hi: 1.0 };
        }
        if lo == hi {
            let d = (lo.abs() / 10.0).max(1.0);
            lo -= d;
            hi += d;
        }
        let span = hi - lo;
        let p = pad.max(0.0) * span;
        let r = Self {
            lo: lo - p,
            hi: hi + p,
        };
        if r.lo.is_finite() && r.hi.is_finite() && (r.hi - r.lo).is_finite() && r.hi > r.lo {
            r
        } else {
            Self { lo: 0.0, hi: 1.0 }
        }
    }

    /// The span `hi - lo`.
    pub fn span(&self) -> f64 {
        self.hi - self.lo
    }
}

/// A tick step of 1, 2 or 5 times a power of ten giving about `target` intervals over `span`.
pub fn nice_step(span: f64, target: usize) -> f64 {
    let target = target.max(1) as f64;
    let raw = span / target;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let m = if norm < 1.5 {
        1.0
    } else if norm < 3.5 {
        2.0
    } else if norm < 7.5 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Tick positions: the multiples of a nice step inside `range`, about `target` intervals.
/// Returns the step and the ticks (at most 50).
pub fn ticks(range: Range, target: usize) -> (f64, Vec<f64>) {
    let step = nice_step(range.span(), target);
    let first = (range.lo / step).ceil();
    let mut out = Vec::new();
    for i in 0..MAX_TICKS {
        let t = (first + i as f64) * step;
        if t > range.hi + 1e-9 * step {
            break;
        }
        // Snap values like 2.9999999 and -0.0.
        let t = if t.abs() < 1e-9 * step { 0.0 } else { t };
        out.push(t);
    }
    (step, out)
}

/// The label of tick `value` for ticks `step` apart: as many decimals as the step needs,
/// scientific notation for very large or very small steps.
pub fn tick_label(value: f64, step: f64) -> String {
    if !(value.is_finite() && step.is_finite() && step > 0.0) {
        return String::new();
    }
    let mag = step.abs().log10().floor();
    if !(-4.0..7.0).contains(&mag) {
        if value == 0.0 {
            return "0".to_string();
        }
        return format!("{value:.1e}");
    }
    let decimals = (-mag).max(0.0) as usize;
    let s = format!("{value:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_one_two_five() {
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(10.0, 10), 1.0);
        assert_eq!(nice_step(1.0, 4), 0.2); // 0.25 -> 0.2
        assert_eq!(nice_step(180.0, 6), 20.0); // raw 30: norm 3.0 rounds to 2
        assert_eq!(nice_step(0.0, 5), 1.0);
        assert_eq!(nice_step(f64::NAN, 5), 1.0);
    }

    #[test]
    fn ticks_inside_range() {
        let (step, t) = ticks(Range { lo: -0.3, hi: 1.3 }, 4);
        assert!((step - 0.5).abs() < 1e-12);
        assert_eq!(t.len(), 3);
        assert!((t[0] - 0.0).abs() < 1e-12 && (t[2] - 1.0).abs() < 1e-12);
        assert_eq!(tick_label(t[1], step), "0.5");
        assert_eq!(tick_label(-0.0, 1.0), "0");
        assert_eq!(tick_label(100.0, 50.0), "100");
        assert_eq!(tick_label(2e9, 1e9), "2.0e9");
    }

    #[test]
    fn ranges_handle_degenerate_input() {
        assert_eq!(Range::of([].into_iter(), 0.05), Range { lo: 0.0, hi: 1.0 });
        assert_eq!(
            Range::of([f64::NAN].into_iter(), 0.05),
            Range { lo: 0.0, hi: 1.0 }
        );
        let r = Range::of([3.0].into_iter(), 0.0);
        assert_eq!(r, Range { lo: 2.0, hi: 4.0 });
        let r = Range::of([0.0, 10.0, f64::INFINITY].into_iter(), 0.1);
        assert_eq!(r, Range { lo: -1.0, hi: 11.0 });
        let r = Range::of([-f64::MAX, f64::MAX].into_iter(), 0.1);
        assert_eq!(r, Range { lo: 0.0, hi: 1.0 });
    }
}
