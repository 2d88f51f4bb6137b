//! Two-sided inequality rows `lo <= r <= hi` of the interior point: slacks
//! `t_l = r - lo`, `t_u = hi - r` (both `> 0`) and their duals `z_l`, `z_u`
//! (`> 0`); a side with an infinite bound is absent (its entries stay 0).
//!
//! Newton: `dt_l = dr + R_l`, `dt_u = -dr + R_u` (`R_l = r - lo - t_l`,
//! `R_u = hi - r - t_u`), `dz = -(R_c + z dt) / t` with the complementarity
//! residual `R_c` (`t z` in the predictor, `t z + dt_a dz_a - sigma mu` in
//! the corrector). Eliminated, the rows add `D' Sigma D` to the Hessian
//! (`Sigma = z_l / t_l + z_u / t_u`) and `D' w` to the gradient
//! ([`Bounds::gradient_term`]).

use nalgebra::DVector;

/// Fraction of the way to the boundary a step may go.
pub const TO_BOUNDARY: f64 = 0.995;

/// The slacks and duals of a set of inequality rows.
#[derive(Debug, Clone)]
pub struct Bounds {
    /// Lower bounds.
    pub lo: DVector<f64>,
    /// Upper bounds.
    pub hi: DVector<f64>,
    /// Lower slacks.
    pub tl: DVector<f64>,
    /// Lower duals.
    pub zl: DVector<f64>,
    /// Upper slacks.
    pub tu: DVector<f64>,
    /// Upper duals.
    pub zu: DVector<f64>,
}

/// A Newton direction of the slacks and duals.
#[derive(Debug, Clone)]
pub struct BoundsStep {
    /// Lower slacks.
    pub tl: DVector<f64>,
    /// Lower duals.
    pub zl: DVector<f64>,
    /// Upper slacks.
    pub tu: DVector<f64>,
    /// Upper duals.
    pub zu: DVector<f64>,
}

impl BoundsStep {
    /// `self += s`.
    pub fn add(&mut self, s: &BoundsStep) {
        self.tl += &s.tl;
        self.zl += &s.zl;
        self.tu += &s.tu;
        self.zu += &s.zu;
    }
}

/// The complementarity residuals `(R_cl, R_cu)` of a Newton system.
pub type Compl = (DVector<f64>, DVector<f64>);

impl Bounds {
    /// Slacks at the row values `r` (at least 1), duals 1.
    pub fn new(lo: DVector<f64>, hi: DVector<f64>, r: &DVector<f64>) -> Self {
        let n = lo.len();
        let side = |b: &DVector<f64>, f: &dyn Fn(usize) -> f64| {
            DVector::from_fn(n, |i, _| if b[i].is_finite() { f(i) } else { 0.0 })
        };
        let tl = side(&lo, &|i| (r[i] - lo[i]).max(1.0));
        let tu = side(&hi, &|i| (hi[i] - r[i]).max(1.0));
        let zl = side(&lo, &|_| 1.0);
        let zu = side(&hi, &|_| 1.0);
        Self {
            lo,
            hi,
            tl,
            zl,
            tu,
            zu,
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.lo.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.lo.is_empty()
    }

    /// Number of finite sides.
    pub fn sides(&self) -> usize {
        self.lo.iter().filter(|v| v.is_finite()).count()
            + self.hi.iter().filter(|v| v.is_finite()).count()
    }

    /// `sum t z` over both sides.
    pub fn complementarity(&self) -> f64 {
        self.tl.dot(&self.zl) + self.tu.dot(&self.zu)
    }

    /// `z_u - z_l`: the rows' multipliers (positive on an active upper bound).
    pub fn multiplier(&self) -> DVector<f64> {
        &self.zu - &self.zl
    }

    /// Primal residuals `(R_l, R_u)` at row values `r`.
    pub fn residuals(&self, r: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let n = self.len();
        let rl = DVector::from_fn(n, |i, _| {
            if self.lo[i].is_finite() {
                r[i] - self.lo[i] - self.tl[i]
            } else {
                0.0
            }
        });
        let ru = DVector::from_fn(n, |i, _| {
            if self.hi[i].is_finite() {
                self.hi[i] - r[i] - self.tu[i]
            } else {
                0.0
            }
        });
        (rl, ru)
    }

    /// The predictor's complementarity residuals `t z`.
    pub fn affine_compl(&self) -> Compl {
        (
            self.tl.component_mul(&self.zl),
            self.tu.component_mul(&self.zu),
        )
    }

    /// The corrector's: `t z + dt_a dz_a - sigma mu` on the finite sides.
    pub fn corrector_compl(&self, aff: &BoundsStep, sigma_mu: f64) -> Compl {
        let n = self.len();
        let f = |t: &DVector<f64>,
                 z: &DVector<f64>,
                 dt: &DVector<f64>,
                 dz: &DVector<f64>,
                 b: &DVector<f64>| {
            DVector::from_fn(n, |i, _| {
                if b[i].is_finite() {
                    t[i] * z[i] + dt[i] * dz[i] - sigma_mu
                } else {
                    0.0
                }
            })
        };
        (
            f(&self.tl, &self.zl, &aff.tl, &aff.zl, &self.lo),
            f(&self.tu, &self.zu, &aff.tu, &aff.zu, &self.hi),
        )
    }

    /// `Sigma = z_l / t_l + z_u / t_u`.
    pub fn sigma(&self) -> DVector<f64> {
        DVector::from_fn(self.len(), |i, _| {
            let mut s = 0.0;
            if self.lo[i].is_finite() {
                s += self.zl[i] / self.tl[i];
            }
            if self.hi[i].is_finite() {
                s += self.zu[i] / self.tu[i];
            }
            s
        })
    }

    /// `w = (R_cl + z_l R_l) / t_l - (R_cu + z_u R_u) / t_u`: the rows'
    /// part `D' w` of the eliminated system's gradient.
    pub fn gradient_term(&self, res: &(DVector<f64>, DVector<f64>), rc: &Compl) -> DVector<f64> {
        DVector::from_fn(self.len(), |i, _| {
            let mut w = 0.0;
            if self.lo[i].is_finite() {
                w += (rc.0[i] + self.zl[i] * res.0[i]) / self.tl[i];
            }
            if self.hi[i].is_finite() {
                w -= (rc.1[i] + self.zu[i] * res.1[i]) / self.tu[i];
            }
            w
        })
    }

    /// The slacks' and duals' direction from the rows' direction `dr`.
    pub fn step(
        &self,
        dr: &DVector<f64>,
        res: &(DVector<f64>, DVector<f64>),
        rc: &Compl,
    ) -> BoundsStep {
        let n = self.len();
        let mut s = BoundsStep {
            tl: DVector::zeros(n),
            zl: DVector::zeros(n),
            tu: DVector::zeros(n),
            zu: DVector::zeros(n),
        };
        for i in 0..n {
            if self.lo[i].is_finite() {
                s.tl[i] = dr[i] + res.0[i];
                s.zl[i] = -(rc.0[i] + self.zl[i] * s.tl[i]) / self.tl[i];
            }
            if self.hi[i].is_finite() {
                s.tu[i] = -dr[i] + res.1[i];
                s.zu[i] = -(rc.1[i] + self.zu[i] * s.tu[i]) / self.tu[i];
            }
        }
        s
    }

    /// The longest step `<= 1` keeping slacks and duals nonnegative.
    pub fn max_step(&self, s: &BoundsStep) -> f64 {
        let mut a: f64 = 1.0;
        let mut limit = |v: &DVector<f64>, dv: &DVector<f64>, b: &DVector<f64>| {
            for i in 0..v.len() {
                if b[i].is_finite() && dv[i] < 0.0 {
                    a = a.min(-v[i] / dv[i]);
                }
            }
        };
        limit(&self.tl, &s.tl, &self.lo);
        limit(&self.zl, &s.zl, &self.lo);
        limit(&self.tu, &s.tu, &self.hi);
        limit(&self.zu, &s.zu, &self.hi);
        a
    }

    /// `sum (t + a dt)(z + a dz)`.
    pub fn complementarity_after(&self, s: &BoundsStep, a: f64) -> f64 {
        let f = |t: &DVector<f64>, z: &DVector<f64>, dt: &DVector<f64>, dz: &DVector<f64>| {
            (0..t.len())
                .map(|i| (t[i] + a * dt[i]) * (z[i] + a * dz[i]))
                .sum::<f64>()
        };
        f(&self.tl, &self.zl, &s.tl, &s.zl) + f(&self.tu, &self.zu, &s.tu, &s.zu)
    }

    /// The Newton equations' left-hand sides at a direction `s` of the
    /// slacks and duals and `dr` of the row values, on the finite sides:
    /// the primal residuals' change `(dr - dt_l, -dr - dt_u)` and the
    /// complementarity's `(z_l dt_l + t_l dz_l, z_u dt_u + t_u dz_u)`.
    pub fn linear_parts(
        &self,
        dr: &DVector<f64>,
        s: &BoundsStep,
    ) -> ((DVector<f64>, DVector<f64>), Compl) {
        let n = self.len();
        let side = |b: &DVector<f64>, f: &dyn Fn(usize) -> f64| {
            DVector::from_fn(n, |i, _| if b[i].is_finite() { f(i) } else { 0.0 })
        };
        let primal = (
            side(&self.lo, &|i| dr[i] - s.tl[i]),
            side(&self.hi, &|i| -dr[i] - s.tu[i]),
        );
        let compl = (
            side(&self.lo, &|i| self.zl[i] * s.tl[i] + self.tl[i] * s.zl[i]),
            side(&self.hi, &|i| self.zu[i] * s.tu[i] + self.tu[i] * s.zu[i]),
        );
        (primal, compl)
    }

    /// Take the step `a s`.
    pub fn update(&mut self, s: &BoundsStep, a: f64) {
        self.tl.axpy(a, &s.tl, 1.0);
        self.zl.axpy(a, &s.zl, 1.0);
        self.tu.axpy(a, &s.tu, 1.0);
        self.zu.axpy(a, &s.zu, 1.0);
    }
}
