//! A dense Cholesky factorisation `A = L L'` whose pivots are floored
//! instead of failing on round-off.
//!
//! Near an interior point's solution the Riccati recursion's matrices mix
//! huge entries (`Sigma` of active rows, carried back in `P`) with the
//! proximal term's tiny curvature; a pivot of a positive definite matrix
//! can then come out zero or slightly negative by cancellation. Such a
//! pivot is raised to [`PIVOT_FLOOR`] times its row's original diagonal
//! (what HPIPM does in its factorisations, too); a pivot clearly negative
//! (below `-INDEFINITE` times the largest diagonal entry: round-off in
//! the other rows' huge entries reaches a row of small ones) is an
//! indefinite matrix and an error. The interior point measures its residuals on the true data, so a
//! floored pivot only makes that iteration's direction less exact.

use super::dense::axpy;

/// A pivot below this fraction of its original diagonal entry is raised to it.
pub const PIVOT_FLOOR: f64 = 1e-13;

/// A pivot below `-INDEFINITE` times the largest diagonal entry: the
/// matrix is not positive semidefinite.
pub const INDEFINITE: f64 = 1e-6;

/// Factor the symmetric `a` (n x n, leading dimension `ld`; its lower
/// triangle read) in place: its lower triangle becomes `L` (the strict
/// upper triangle is not touched). Column by column (each column's update
/// an axpy of the earlier columns, contiguous in memory). Returns the
/// number of floored pivots.
pub fn factor_in_place(a: &mut [f64], ld: usize, n: usize) -> Result<usize, String> {
    let scale = (0..n).fold(0.0f64, |m, i| m.max(a[i + i * ld].abs()));
    let tiny = f64::MIN_POSITIVE * scale.max(1.0);
    let mut floored = 0;
    for j in 0..n {
        let (done, rest) = a.split_at_mut(j * ld);
        let col = &mut rest[j..n];
        let diag = col[0].abs().max(tiny);
        for k in 0..j {
            let lk = &done[k * ld + j..k * ld + n];
            let ljk = lk[0];
            if ljk != 0.0 {
                axpy(-ljk, lk, col);
            }
        }
        let mut d = col[0];
        if d < -INDEFINITE * diag || d.is_nan() {
            return Err(format!("matrix not positive definite (pivot {j}: {d:e})"));
        }
        if d <= PIVOT_FLOOR * diag {
            d = PIVOT_FLOOR * diag;
            floored += 1;
        }
        let ljj = d.sqrt();
        col[0] = ljj;
        let inv = 1.0 / ljj;
        for v in &mut col[1..] {
            *v *= inv;
        }
    }
    Ok(floored)
}
