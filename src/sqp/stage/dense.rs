//! Small dense kernels on column-major slices for the Riccati recursion:
//! a matrix is a slice whose entry `(i, j)` is at `i + j * ld` (`ld` its
//! leading dimension, at least its rows), a block of a larger matrix the
//! slice from the block's first entry. The loops run down contiguous
//! columns (axpy and dot products), which the compiler vectorises, and
//! allocate nothing: the recursion's blocks are too small (tens of rows)
//! for a blocked BLAS to pay off, and nalgebra's `gemm_tr` on such sizes
//! goes through strided dot products and temporaries.

/// `y (m) += alpha a (m x n) x (n)`.
pub fn gemv_n(alpha: f64, a: &[f64], ld: usize, x: &[f64], y: &mut [f64]) {
    let m = y.len();
    for (j, &xj) in x.iter().enumerate() {
        let s = alpha * xj;
        if s != 0.0 {
            axpy(s, &a[j * ld..j * ld + m], y);
        }
    }
}

/// `y (n) += alpha a' x` for `a` (m x n), `x` (m).
pub fn gemv_t(alpha: f64, a: &[f64], ld: usize, x: &[f64], y: &mut [f64]) {
    let m = x.len();
    for (j, yj) in y.iter_mut().enumerate() {
        *yj += alpha * dot(&a[j * ld..j * ld + m], x);
    }
}

/// `y += a x`.
#[inline]
pub fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// `x' y`.
#[inline]
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    // four partial sums: independent chains the compiler keeps in registers
    let mut s = [0.0f64; 4];
    let (xc, xr) = x.split_at(x.len() - x.len() % 4);
    let yc = &y[..xc.len()];
    for (a, b) in xc.chunks_exact(4).zip(yc.chunks_exact(4)) {
        for i in 0..4 {
            s[i] += a[i] * b[i];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (a, b) in xr.iter().zip(&y[xc.len()..]) {
        t += a * b;
    }
    t
}

/// `c (m x n) = a (m x k) b (k x n)`, every matrix packed (`ld` its rows).
pub fn gemm_nn(a: &[f64], b: &[f64], c: &mut [f64], m: usize, n: usize, k: usize) {
    c[..m * n].fill(0.0);
    for j in 0..n {
        let cj = &mut c[j * m..(j + 1) * m];
        for l in 0..k {
            let s = b[l + j * k];
            if s != 0.0 {
                axpy(s, &a[l * m..(l + 1) * m], cj);
            }
        }
    }
}

/// The lower triangle of `c (n x n, leading dimension ldc) += alpha a' b`
/// for `a`, `b` (r x n, leading dimensions `lda`, `ldb`).
#[allow(clippy::too_many_arguments)]
pub fn syrk_tn_lower(
    alpha: f64,
    a: &[f64],
    lda: usize,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
    (r, n): (usize, usize),
) {
    for j in 0..n {
        let bj = &b[j * ldb..j * ldb + r];
        for i in j..n {
            c[i + j * ldc] += alpha * dot(&a[i * lda..i * lda + r], bj);
        }
    }
}

/// Copy the strict lower triangle of `c` (n x n, leading dimension `ld`)
/// to its upper triangle.
pub fn mirror_lower(c: &mut [f64], ld: usize, n: usize) {
    for j in 0..n {
        for i in j + 1..n {
            c[j + i * ld] = c[i + j * ld];
        }
    }
}

/// `b <- L^-1 b` for the lower triangular `l` (n x n, leading dimension
/// `ldl`) and `b` (n x ncols, leading dimension `ldb`).
pub fn trsm_lower(l: &[f64], ldl: usize, n: usize, b: &mut [f64], ldb: usize, ncols: usize) {
    for c in 0..ncols {
        let col = &mut b[c * ldb..c * ldb + n];
        for j in 0..n {
            let lj = &l[j * ldl..j * ldl + n];
            let y = col[j] / lj[j];
            col[j] = y;
            if y != 0.0 {
                let (_, rest) = col.split_at_mut(j + 1);
                axpy(-y, &lj[j + 1..n], rest);
            }
        }
    }
}

/// `b <- L^-T b` for the lower triangular `l` (n x n, leading dimension
/// `ldl`) and `b` (n x ncols, leading dimension `ldb`).
pub fn trsm_lower_tr(l: &[f64], ldl: usize, n: usize, b: &mut [f64], ldb: usize, ncols: usize) {
    for c in 0..ncols {
        let col = &mut b[c * ldb..c * ldb + n];
        for j in (0..n).rev() {
            let lj = &l[j * ldl..j * ldl + n];
            let s = dot(&lj[j + 1..n], &col[j + 1..n]);
            col[j] = (col[j] - s) / lj[j];
        }
    }
}
