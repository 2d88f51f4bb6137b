//! Axis ranges that are always finite, non-degenerate and safe for plotters.

/// Largest magnitude an axis may reach; beyond this plotters' tick
/// computation would overflow.
const LIMIT: f64 = 1e300;
/// Smallest positive value on a logarithmic axis.
const LOG_FLOOR: f64 = 1e-300;

/// Whether `v` can be placed on a linear axis: finite and at most
/// [`LIMIT`] in magnitude (larger values would overflow pixel coordinates).
pub(super) fn drawable(v: f64) -> bool {
    v.is_finite() && v.abs() <= LIMIT
}

/// Whether `v` can be placed on a logarithmic axis.
pub(super) fn log_drawable(v: f64) -> bool {
    drawable(v) && v >= LOG_FLOOR
}

/// Running minimum and maximum of the finite values seen so far.
#[derive(Debug, Clone, Copy)]
pub(super) struct Extent {
    lo: f64,
    hi: f64,
}

impl Extent {
    /// An extent holding no value yet.
    pub(super) fn new() -> Self {
        Extent {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    /// Includes `v` if it is [`drawable`].
    pub(super) fn add(&mut self, v: f64) {
        if drawable(v) {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    /// Minimum and maximum, if any value was added.
    pub(super) fn bounds(self) -> Option<(f64, f64)> {
        (self.lo <= self.hi).then_some((self.lo, self.hi))
    }

    /// A linear axis range covering the values, widened by `pad` (a fraction
    /// of the span) on each side. Empty gives `0..1`; a single value `v` gives
    /// `v ± 10 %` (or `-1..1` for zero).
    pub(super) fn linear(self, pad: f64) -> (f64, f64) {
        let Some((lo, hi)) = self.bounds() else {
            return (0.0, 1.0);
        };
        let (lo, hi) = (lo.clamp(-LIMIT, LIMIT), hi.clamp(-LIMIT, LIMIT));
        let mag = lo.abs().max(hi.abs());
        if mag == 0.0 {
            return (-1.0, 1.0);
        }
        if hi - lo <= mag * 1e-9 {
            let c = 0.5 * (lo + hi);
            return (c - 0.1 * mag, c + 0.1 * mag);
        }
        let p = (hi - lo) * pad;
        (lo - p, hi + p)
    }

    /// A logarithmic axis range covering the values (which must be positive
    /// to have been added meaningfully), widened by `pad` (a fraction of the
    /// span in decades) on each side. Empty gives `1e-3..1`; a single value
    /// `v` gives `v/10..10v`.
    pub(super) fn log(self, pad: f64) -> (f64, f64) {
        let Some((lo, hi)) = self.bounds() else {
            return (1e-3, 1.0);
        };
        let (lo, hi) = (lo.clamp(LOG_FLOOR, LIMIT), hi.clamp(LOG_FLOOR, LIMIT));
        if hi / lo < 1.0 + 1e-9 {
            return (lo / 10.0, hi * 10.0);
        }
        let f = (hi / lo).powf(pad);
        (lo / f, hi * f)
    }
}

#[cfg(test)]
mod tests {
    use super::Extent;

    fn ext(v: &[f64]) -> Extent {
        let mut e = Extent::new();
        for &x in v {
            e.add(x);
        }
        e
    }

    #[test]
    fn linear_ranges_are_sane() {
        assert_eq!(ext(&[]).linear(0.05), (0.0, 1.0));
        assert_eq!(ext(&[f64::NAN, f64::INFINITY]).linear(0.0), (0.0, 1.0));
        assert_eq!(ext(&[f64::MAX, -1e301]).linear(0.0), (0.0, 1.0));
        assert_eq!(ext(&[0.0, 0.0]).linear(0.0), (-1.0, 1.0));
        let (lo, hi) = ext(&[2.0]).linear(0.0);
        assert!(lo < 2.0 && hi > 2.0);
        assert_eq!(ext(&[1.0, 3.0]).linear(0.0), (1.0, 3.0));
        let (lo, hi) = ext(&[-1e300, 1e300]).linear(0.05);
        assert!((hi - lo).is_finite());
    }

    #[test]
    fn log_ranges_are_sane() {
        assert_eq!(ext(&[]).log(0.0), (1e-3, 1.0));
        let (lo, hi) = ext(&[1e-4]).log(0.0);
        assert!(lo < 1e-4 && hi > 1e-4 && lo > 0.0);
        let (lo, hi) = ext(&[1e-2, 1.0]).log(0.5);
        assert!((lo - 1e-3).abs() < 1e-12 && (hi - 10.0).abs() < 1e-9);
    }
}
