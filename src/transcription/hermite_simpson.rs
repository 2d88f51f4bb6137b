//! Hermite-Simpson collocation in separated form: each interval has a
//! midpoint with its own state and control. With `f = (w, a)`:
//!
//! ```text
//! x_m     = (x_k + x_{k+1}) / 2 + h/8 (f_k - f_{k+1})      (Hermite interpolant)
//! x_{k+1} = x_k + h/6 (f_k + 4 f_m + f_{k+1})              (Simpson quadrature)
//! ```
//!
//! Points are numbered node 0, mid 0, node 1, mid 1, ...; controls are
//! piecewise quadratic through (node, midpoint, node).

use super::{var_of, LinearRow, Scheme};
use crate::torque::Interpolation;

/// The Hermite-Simpson scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct HermiteSimpson;

impl Scheme for HermiteSimpson {
    fn name(&self) -> &'static str {
        crate::ocp::Scheme::HermiteSimpson.name()
    }
    fn point_times(&self, t_end: f64, n: usize) -> Vec<f64> {
        (0..=2 * n)
            .map(|p| t_end * p as f64 / (2 * n) as f64)
            .collect()
    }
    fn is_node(&self, p: usize) -> bool {
        p.is_multiple_of(2)
    }
    fn quadrature_weights(&self, t_end: f64, n: usize) -> Vec<f64> {
        let h = t_end / n as f64;
        (0..=2 * n)
            .map(|p| {
                if p % 2 == 1 {
                    4.0 * h / 6.0
                } else if p == 0 || p == 2 * n {
                    h / 6.0
                } else {
                    2.0 * h / 6.0
                }
            })
            .collect()
    }
    fn node_point(&self, k: usize) -> usize {
        2 * k
    }
    fn defects(&self, t_end: f64, n: usize, segments: usize) -> Vec<LinearRow> {
        let (phi, w, acc) = (0, segments, 2 * segments);
        let var = |p: usize, off: usize, i: usize| var_of(segments, p, off, i);
        let h = t_end / n as f64;
        let mut rows = Vec::with_capacity(16 * n * segments / 4);
        for k in 0..n {
            let (p0, pm, p1) = (2 * k, 2 * k + 1, 2 * k + 2);
            for i in 0..segments {
                for (x, dx) in [(phi, w), (w, acc)] {
                    // interpolation: x_m - (x0 + x1)/2 - h/8 (f0 - f1) = 0
                    rows.push(LinearRow {
                        terms: vec![
                            (var(pm, x, i), 1.0),
                            (var(p0, x, i), -0.5),
                            (var(p1, x, i), -0.5),
                            (var(p0, dx, i), -h / 8.0),
                            (var(p1, dx, i), h / 8.0),
                        ],
                        rhs: 0.0,
                    });
                    // Simpson: x1 - x0 - h/6 (f0 + 4 fm + f1) = 0
                    rows.push(LinearRow {
                        terms: vec![
                            (var(p1, x, i), 1.0),
                            (var(p0, x, i), -1.0),
                            (var(p0, dx, i), -h / 6.0),
                            (var(pm, dx, i), -4.0 * h / 6.0),
                            (var(p1, dx, i), -h / 6.0),
                        ],
                        rhs: 0.0,
                    });
                }
            }
        }
        rows
    }
    fn interpolation(&self) -> Interpolation {
        Interpolation::Quadratic
    }
}
