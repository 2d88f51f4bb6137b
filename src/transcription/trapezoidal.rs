//! Trapezoidal collocation: points are the mesh nodes; over each interval
//! `phi_{k+1} - phi_k = h/2 (w_k + w_{k+1})` and
//! `w_{k+1} - w_k = h/2 (a_k + a_{k+1})`; controls piecewise linear.

use super::{var_of, LinearRow, Scheme};
use crate::torque::Interpolation;

/// The trapezoidal scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct Trapezoidal;

impl Scheme for Trapezoidal {
    fn name(&self) -> &'static str {
        crate::ocp::Scheme::Trapezoidal.name()
    }
    fn point_times(&self, t_end: f64, n: usize) -> Vec<f64> {
        (0..=n).map(|k| t_end * k as f64 / n as f64).collect()
    }
    fn is_node(&self, _p: usize) -> bool {
        true
    }
    fn quadrature_weights(&self, t_end: f64, n: usize) -> Vec<f64> {
        let h = t_end / n as f64;
        (0..=n)
            .map(|k| if k == 0 || k == n { 0.5 * h } else { h })
            .collect()
    }
    fn node_point(&self, k: usize) -> usize {
        k
    }
    fn defects(&self, t_end: f64, n: usize, segments: usize) -> Vec<LinearRow> {
        let (phi, w, acc) = (0, segments, 2 * segments);
        let var = |p: usize, off: usize, i: usize| var_of(segments, p, off, i);
        let h = t_end / n as f64;
        let mut rows = Vec::with_capacity(8 * n * segments / 4);
        for k in 0..n {
            for i in 0..segments {
                for (x, dx) in [(phi, w), (w, acc)] {
                    rows.push(LinearRow {
                        terms: vec![
                            (var(k + 1, x, i), 1.0),
                            (var(k, x, i), -1.0),
                            (var(k, dx, i), -0.5 * h),
                            (var(k + 1, dx, i), -0.5 * h),
                        ],
                        rhs: 0.0,
                    });
                }
            }
        }
        rows
    }
    fn interpolation(&self) -> Interpolation {
        Interpolation::Linear
    }
}
