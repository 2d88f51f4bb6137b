//! The SQP's QP in stage form: from the NLP's [`StageStructure`] and the
//! values the SQP holds (gradient, constraints, Jacobian, Hessian model) a
//! [`StageQp`]; its solution mapped back to the step and one multiplier per
//! NLP row, as [`super::super::qp::QpSubproblem::solve`] returns them.
//!
//! Stage `k`'s dynamics rows `R_k` determine its unknowns `U_k` (its
//! dependent variables, then the next state's entries that are not inputs)
//! from `z_k = (s_k, u_k)`: with `S` the rows' Jacobian on `U_k` (square,
//! invertible) and `K` on `z_k`, `d_U = S^-1 (l - c) - S^-1 K z_k`. Every
//! variable a stage row, the Hessian or the next state needs is then an
//! affine function of `z_k`. The dynamics rows' multipliers, left out of
//! the stage QP, follow from the stationarity of the full QP on `U_k`:
//! `S' lambda_R = -(H d + g + J' lambda)_U`, stage by stage backwards (a
//! stage's unknowns meet only its own and the next stage's dynamics rows).

use super::super::nlp::{Nlp, RowRole, StageStructure};
use super::super::qp::QpOutcome;
use super::ipm::{self, IpmSettings};
use super::riccati::{GlobalRow, Stage, StageQp};
use nalgebra::{DMatrix, DVector};
use std::collections::HashMap;

/// `(Jacobian value index, table index)` entries of a row.
type Entries = Vec<(usize, usize)>;

/// One stage's variables and rows, as indices into its table: `z_k`'s
/// variables first (state, input), then the unknowns `U_k`.
#[derive(Debug, Clone)]
struct StageMap {
    ns: usize,
    nu: usize,
    /// NLP variables of `z_k`.
    z: Vec<usize>,
    /// NLP variables of `U_k` (dependents first).
    unknowns: Vec<usize>,
    /// Home dependents (the first of `unknowns`).
    ndep: usize,
    /// Dynamics rows and their entries.
    dynamics: Vec<(usize, Entries)>,
    /// Table index of each next-state variable.
    next: Vec<usize>,
    /// Stage rows and their entries.
    rows: Vec<(usize, Entries)>,
}

impl StageMap {
    fn nz(&self) -> usize {
        self.ns + self.nu
    }
}

/// Per stage, the affine map of the unknowns: `d_U = x0 + X z_k`.
struct Unknowns {
    x: DMatrix<f64>,
    x0: DVector<f64>,
    /// LU of `S'` (the multiplier recovery).
    st_lu: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

/// A stage-structured QP subproblem with a fixed pattern.
pub struct StageSubproblem {
    n: usize,
    m: usize,
    stages: Vec<StageMap>,
    /// Home `(stage, table index)` of each variable.
    home: Vec<(usize, usize)>,
    /// Global rows and their `(Jacobian value index, variable)` entries.
    global: Vec<(usize, Vec<(usize, usize)>)>,
    /// Hessian entries `(stage, table i, table j)` in the QP pattern's order.
    hess: Vec<(usize, usize, usize)>,
    /// The QP's Hessian pattern.
    hess_pattern: Vec<(usize, usize)>,
    /// Jacobian entries `(value index, column)` of each row.
    row_entries: Vec<Vec<(usize, usize)>>,
    /// Whether each row is an equality (`l == u`).
    eq_rows: Vec<bool>,
    /// Linear inequality rows on fixed variables alone (each fixed by a
    /// linear equality row of one entry): their value is the fixes', so
    /// they are left out of the interior point (where their slacks would
    /// vanish with the equalities', a degenerate pair) and get multiplier 0;
    /// [`Self::solve`] checks that the step keeps them in their bounds.
    determined: Vec<usize>,
    settings: IpmSettings,
}

/// The table of stage `k`: variable -> table index.
fn table(z: &[usize], unknowns: &[usize]) -> HashMap<usize, usize> {
    z.iter()
        .chain(unknowns)
        .enumerate()
        .map(|(t, &v)| (v, t))
        .collect()
}

/// The entries of `rows` in stage `k`'s table, or an error naming a row
/// that reaches outside it.
fn entries_in(
    rows: &[usize],
    row_entries: &[Vec<(usize, usize)>],
    tab: &HashMap<usize, usize>,
    k: usize,
) -> Result<Vec<(usize, Entries)>, String> {
    rows.iter()
        .map(|&r| {
            let e = row_entries[r]
                .iter()
                .map(|&(j, c)| {
                    tab.get(&c)
                        .map(|&t| (j, t))
                        .ok_or_else(|| format!("row {r} of stage {k} reaches variable {c}"))
                })
                .collect::<Result<Entries, String>>()?;
            Ok((r, e))
        })
        .collect()
}

/// The unknowns `U_k` of each stage: its dependents, then the next
/// state's variables that are not inputs.
fn stage_unknowns(st: &StageStructure, k: usize) -> Vec<usize> {
    let s = &st.stages[k];
    let mut u = s.dependent.clone();
    if let Some(next) = st.stages.get(k + 1) {
        u.extend(next.state.iter().filter(|v| !s.input.contains(v)));
    }
    u
}

/// The linear inequality stage rows whose variables are all fixed by
/// linear one-entry equality rows.
fn determined_rows(
    nlp: &dyn Nlp,
    row_entries: &[Vec<(usize, usize)>],
    by_role: &[(Vec<usize>, Vec<usize>)],
) -> Vec<usize> {
    let (l, u) = nlp.constraint_bounds();
    let mut fixed = vec![false; nlp.num_vars()];
    for (r, e) in row_entries.iter().enumerate() {
        if e.len() == 1 && l[r] == u[r] && nlp.is_linear_row(r) {
            fixed[e[0].1] = true;
        }
    }
    by_role
        .iter()
        .flat_map(|(_, rows)| rows.iter().copied())
        .filter(|&r| {
            l[r] != u[r] && nlp.is_linear_row(r) && row_entries[r].iter().all(|&(_, c)| fixed[c])
        })
        .collect()
}

/// The home `(stage, table index)` of every variable.
fn homes(st: &StageStructure, maps: &[StageMap], n: usize) -> Result<Vec<(usize, usize)>, String> {
    let mut home = vec![(usize::MAX, 0); n];
    let mut set = |v: usize, h: (usize, usize)| -> Result<(), String> {
        if v >= n || home[v].0 != usize::MAX {
            return Err(format!("variable {v} has no single home stage"));
        }
        home[v] = h;
        Ok(())
    };
    let states: std::collections::HashSet<usize> = st
        .stages
        .iter()
        .flat_map(|s| s.state.iter().copied())
        .collect();
    for (k, (s, map)) in st.stages.iter().zip(maps).enumerate() {
        for (t, &v) in s.state.iter().enumerate() {
            set(v, (k, t))?;
        }
        for (t, &v) in s.input.iter().enumerate() {
            if !states.contains(&v) {
                set(v, (k, map.ns + t))?;
            }
        }
        for (t, &v) in s.dependent.iter().enumerate() {
            set(v, (k, map.nz() + t))?;
        }
    }
    match home.iter().position(|h| h.0 == usize::MAX) {
        Some(v) => Err(format!("variable {v} has no home stage")),
        None => Ok(home),
    }
}

impl StageSubproblem {
    /// Check the structure against the NLP and map its rows and the QP's
    /// Hessian pattern `hess_pattern` onto the stages.
    pub fn new(
        nlp: &dyn Nlp,
        st: &StageStructure,
        hess_pattern: &[(usize, usize)],
    ) -> Result<Self, String> {
        let n = nlp.num_vars();
        let m = nlp.constraint_bounds().0.len();
        if st.rows.len() != m || st.stages.len() < 2 {
            return Err("stage structure does not match the NLP".into());
        }
        let mut row_entries = vec![Vec::new(); m];
        for (j, &(r, c)) in nlp.jacobian_pattern().iter().enumerate() {
            row_entries[r].push((j, c));
        }
        let nst = st.stages.len();
        let mut by_role = vec![(Vec::new(), Vec::new()); nst];
        let mut global = Vec::new();
        for (r, role) in st.rows.iter().enumerate() {
            match *role {
                RowRole::Dynamics(k) if k + 1 < nst => by_role[k].0.push(r),
                RowRole::Stage(k) if k < nst => by_role[k].1.push(r),
                RowRole::Global => global.push((r, row_entries[r].clone())),
                _ => return Err(format!("row {r} names a stage out of range")),
            }
        }
        let determined = determined_rows(nlp, &row_entries, &by_role);
        for (_, rows) in by_role.iter_mut() {
            rows.retain(|r| !determined.contains(r));
        }
        let mut maps = Vec::with_capacity(nst);
        for (k, (dyn_rows, rows)) in by_role.iter().enumerate() {
            maps.push(Self::stage_map(st, k, dyn_rows, rows, &row_entries)?);
        }
        let home = homes(st, &maps, n)?;
        let hess = hess_pattern
            .iter()
            .map(|&(i, j)| {
                let ((ki, ti), (kj, tj)) = (home[i], home[j]);
                let lim = maps[ki].nz() + maps[ki].ndep;
                if ki != kj || ti >= lim || tj >= lim {
                    return Err(format!("Hessian entry ({i}, {j}) joins two stages"));
                }
                Ok((ki, ti, tj))
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Self {
            n,
            m,
            stages: maps,
            home,
            global,
            hess,
            hess_pattern: hess_pattern.to_vec(),
            row_entries,
            eq_rows: {
                let (l, u) = nlp.constraint_bounds();
                l.iter().zip(u).map(|(a, b)| a == b).collect()
            },
            settings: IpmSettings::default(),
            determined,
        })
    }

    /// Stage `k`'s map; checks that its dynamics rows are as many as its
    /// unknowns and that its rows stay in its table.
    fn stage_map(
        st: &StageStructure,
        k: usize,
        dyn_rows: &[usize],
        rows: &[usize],
        row_entries: &[Vec<(usize, usize)>],
    ) -> Result<StageMap, String> {
        let s = &st.stages[k];
        let z: Vec<usize> = s.state.iter().chain(&s.input).copied().collect();
        let unknowns = stage_unknowns(st, k);
        if dyn_rows.len() != unknowns.len() {
            return Err(format!(
                "stage {k}: {} dynamics rows for {} unknowns",
                dyn_rows.len(),
                unknowns.len()
            ));
        }
        let tab = table(&z, &unknowns);
        let next = match st.stages.get(k + 1) {
            Some(nx) => nx.state.iter().map(|v| tab[v]).collect(),
            None => Vec::new(),
        };
        Ok(StageMap {
            ns: s.state.len(),
            nu: s.input.len(),
            ndep: s.dependent.len(),
            dynamics: entries_in(dyn_rows, row_entries, &tab, k)?,
            rows: entries_in(rows, row_entries, &tab, k)?,
            z,
            unknowns,
            next,
        })
    }

    /// Duality-gap tolerance of the following solves.
    pub fn set_gap_tolerance(&mut self, tol: f64) {
        self.settings.tol_gap = tol;
    }

    /// The interior point's settings.
    pub fn settings_mut(&mut self) -> &mut IpmSettings {
        &mut self.settings
    }
}

/// Add `v` times table entry `t`'s expression to `(coef, off)`.
fn add_expr(coef: &mut DVector<f64>, off: &mut f64, un: &Unknowns, nz: usize, t: usize, v: f64) {
    if t < nz {
        coef[t] += v;
    } else {
        coef.axpy(v, &un.x.row(t - nz).transpose(), 1.0);
        *off += v * un.x0[t - nz];
    }
}

/// The values a QP is built from.
pub struct QpValues<'a> {
    /// Objective gradient.
    pub g: &'a [f64],
    /// Constraint values.
    pub c: &'a [f64],
    /// Jacobian values.
    pub jac: &'a [f64],
    /// Hessian values in the QP's pattern.
    pub hess: &'a [f64],
    /// Proximal term on the Hessian diagonal.
    pub reg: f64,
}

impl StageSubproblem {
    /// The unknowns' maps of every stage but the last.
    fn unknowns(&self, nlp: &dyn Nlp, v: &QpValues) -> Result<Vec<Unknowns>, String> {
        let (l, _) = nlp.constraint_bounds();
        let mut out = Vec::with_capacity(self.stages.len());
        for map in &self.stages {
            let (nz, nq) = (map.nz(), map.unknowns.len());
            let mut s = DMatrix::zeros(nq, nq);
            let mut kz = DMatrix::zeros(nq, nz);
            let mut rhs = DVector::zeros(nq);
            for (i, (r, e)) in map.dynamics.iter().enumerate() {
                rhs[i] = l[*r] - v.c[*r];
                for &(j, t) in e {
                    if t < nz {
                        kz[(i, t)] += v.jac[j];
                    } else {
                        s[(i, t - nz)] += v.jac[j];
                    }
                }
            }
            let lu = s.clone().lu();
            let (x, x0) = if nq == 0 {
                (DMatrix::zeros(0, nz), DVector::zeros(0))
            } else {
                let x = lu.solve(&(-kz)).ok_or("singular dynamics rows")?;
                (x, lu.solve(&rhs).ok_or("singular dynamics rows")?)
            };
            out.push(Unknowns {
                x,
                x0,
                st_lu: s.transpose().lu(),
            });
        }
        Ok(out)
    }

    /// Stage `k`'s Hessian and linear term: `T' H_loc T` and
    /// `T' (g + H_loc t0)` over the home variables `(z, dependents)` with
    /// `d = T z + t0`, `T = [I; X_dep]`.
    fn stage_cost(&self, k: usize, un: &Unknowns, v: &QpValues) -> (DMatrix<f64>, DVector<f64>) {
        let map = &self.stages[k];
        let (nz, nd) = (map.nz(), map.ndep);
        let nh = nz + nd;
        let mut hl = DMatrix::zeros(nh, nh);
        let mut gl = DVector::zeros(nh);
        for (t, &var) in map.z.iter().chain(&map.unknowns[..nd]).enumerate() {
            if self.home[var] == (k, t) {
                gl[t] = v.g[var];
                hl[(t, t)] += v.reg;
            }
        }
        for (e, &(ks, ti, tj)) in self.hess.iter().enumerate() {
            if ks == k {
                hl[(ti, tj)] += v.hess[e];
                if ti != tj {
                    hl[(tj, ti)] += v.hess[e];
                }
            }
        }
        let xd = un.x.rows(0, nd);
        let t0 = un.x0.rows(0, nd);
        let hzz = hl.view((0, 0), (nz, nz));
        let hzd = hl.view((0, nz), (nz, nd));
        let hdd = hl.view((nz, nz), (nd, nd));
        let mut h = hzz.into_owned();
        let hzd_x = hzd * xd;
        h += &hzd_x + hzd_x.transpose();
        h += xd.transpose() * (hdd * xd);
        let mut q = gl.rows(0, nz).into_owned();
        let gd = gl.rows(nz, nd) + hdd * t0;
        q += hzd * t0 + xd.transpose() * gd;
        (h, q)
    }

    /// Stage `k` of the QP.
    fn stage(&self, nlp: &dyn Nlp, k: usize, un: &[Unknowns], v: &QpValues) -> Stage {
        let (l, u) = nlp.constraint_bounds();
        let map = &self.stages[k];
        let nz = map.nz();
        let unk = &un[k];
        let mut st = Stage::empty(map.ns, map.nu, map.next.len());
        (st.h, st.q) = self.stage_cost(k, unk, v);
        for (i, &t) in map.next.iter().enumerate() {
            let mut coef = DVector::zeros(nz);
            let mut off = 0.0;
            add_expr(&mut coef, &mut off, unk, nz, t, 1.0);
            st.dynamics.set_row(i, &coef.transpose());
            st.dynamics_c[i] = off;
        }
        let mut eq = Vec::new();
        let mut ineq = Vec::new();
        for (r, e) in &map.rows {
            let mut coef = DVector::zeros(nz);
            let mut off = v.c[*r];
            for &(j, t) in e {
                add_expr(&mut coef, &mut off, unk, nz, t, v.jac[j]);
            }
            if self.eq_rows[*r] {
                eq.push((coef, l[*r] - off, f64::NAN));
            } else {
                ineq.push((coef, l[*r] - off, u[*r] - off));
            }
        }
        let rows_of = |rows: &[(DVector<f64>, f64, f64)]| {
            DMatrix::from_fn(rows.len(), nz, |i, j| rows[i].0[j])
        };
        st.eq = rows_of(&eq);
        st.eq_rhs = DVector::from_fn(eq.len(), |i, _| eq[i].1);
        st.ineq = rows_of(&ineq);
        st.lo = DVector::from_fn(ineq.len(), |i, _| ineq[i].1);
        st.hi = DVector::from_fn(ineq.len(), |i, _| ineq[i].2);
        st
    }

    /// The global rows.
    fn global_rows(&self, nlp: &dyn Nlp, un: &[Unknowns], v: &QpValues) -> Vec<GlobalRow> {
        let (l, u) = nlp.constraint_bounds();
        self.global
            .iter()
            .map(|(r, e)| {
                let mut terms: Vec<(usize, DVector<f64>)> = Vec::new();
                let mut off = v.c[*r];
                for &(j, var) in e {
                    let (k, t) = self.home[var];
                    let pos = match terms.iter().position(|(kk, _)| *kk == k) {
                        Some(p) => p,
                        None => {
                            terms.push((k, DVector::zeros(self.stages[k].nz())));
                            terms.len() - 1
                        }
                    };
                    let nz = self.stages[k].nz();
                    add_expr(&mut terms[pos].1, &mut off, &un[k], nz, t, v.jac[j]);
                }
                GlobalRow {
                    terms,
                    lo: l[*r] - off,
                    hi: u[*r] - off,
                }
            })
            .collect()
    }

    /// The stage QP at the values `v` and the unknowns' maps.
    fn build(&self, nlp: &dyn Nlp, v: &QpValues) -> Result<(StageQp, Vec<Unknowns>), String> {
        let un = self.unknowns(nlp, v)?;
        let stages = (0..self.stages.len())
            .map(|k| self.stage(nlp, k, &un, v))
            .collect();
        let global = self.global_rows(nlp, &un, v);
        Ok((StageQp { stages, global }, un))
    }
}

impl StageSubproblem {
    /// Solve `min 1/2 d'Hd + g'd` s.t. the linearised constraints, as
    /// [`super::super::qp::QpSubproblem::solve`] does: the step and one
    /// multiplier per NLP row (`L = f + lambda' c`).
    pub fn solve(
        &mut self,
        nlp: &dyn Nlp,
        g: &[f64],
        c: &[f64],
        jac: &[f64],
        hess: &[f64],
        reg: f64,
    ) -> QpOutcome {
        let v = QpValues {
            g,
            c,
            jac,
            hess,
            reg,
        };
        let (qp, un) = match self.build(nlp, &v) {
            Ok(b) => b,
            Err(e) => return QpOutcome::Failed(e),
        };
        match ipm::solve(&qp, &self.settings) {
            Ok(sol) => {
                let d = self.step(&sol.z, &un);
                if let Some(r) = self.broken_determined_row(nlp, &d, &v) {
                    return QpOutcome::Failed(format!(
                        "row {r} on fixed variables breaks its bounds"
                    ));
                }
                let lambda = self.multipliers(&sol, &d, &un, &v);
                QpOutcome::Solved {
                    d,
                    lambda,
                    iterations: sol.iterations,
                    elastic_slack: 0.0,
                }
            }
            Err(e) => QpOutcome::Failed(e),
        }
    }

    /// The stage QP [`Self::solve`] solves at the values `v` (for
    /// benchmarks of the interior point alone and for exports to other
    /// solvers).
    pub fn stage_qp(&self, nlp: &dyn Nlp, v: &QpValues) -> Result<StageQp, String> {
        self.build(nlp, v).map(|(qp, _)| qp)
    }

    /// The interior point's settings.
    pub fn settings(&self) -> &IpmSettings {
        &self.settings
    }

    /// A determined row (on fixed variables) that the step takes out of
    /// its bounds, beyond round-off.
    fn broken_determined_row(&self, nlp: &dyn Nlp, d: &[f64], v: &QpValues) -> Option<usize> {
        let (l, u) = nlp.constraint_bounds();
        self.determined.iter().copied().find(|&r| {
            let e = &self.row_entries[r];
            let val = v.c[r] + e.iter().map(|&(j, c)| v.jac[j] * d[c]).sum::<f64>();
            let tol = 1e-9 * (1.0 + val.abs());
            val < l[r] - tol || val > u[r] + tol
        })
    }

    /// The step in the NLP's variables.
    fn step(&self, z: &[DVector<f64>], un: &[Unknowns]) -> Vec<f64> {
        (0..self.n)
            .map(|var| {
                let (k, t) = self.home[var];
                let nz = self.stages[k].nz();
                if t < nz {
                    z[k][t]
                } else {
                    un[k].x.row(t - nz).dot(&z[k].transpose()) + un[k].x0[t - nz]
                }
            })
            .collect()
    }

    /// One multiplier per NLP row: the stage and global rows' from the
    /// interior point, the dynamics rows' by the backward recovery.
    fn multipliers(
        &self,
        sol: &ipm::IpmSolution,
        d: &[f64],
        un: &[Unknowns],
        v: &QpValues,
    ) -> Vec<f64> {
        let mut lambda = vec![0.0; self.m];
        for (k, map) in self.stages.iter().enumerate() {
            // the stage's rows in order, equalities and inequalities apart
            let (mut ie, mut ii) = (0, 0);
            for (r, _) in &map.rows {
                if self.eq_rows[*r] {
                    lambda[*r] = sol.nu[k][ie];
                    ie += 1;
                } else {
                    lambda[*r] = sol.ineq[k][ii];
                    ii += 1;
                }
            }
        }
        for (g, (r, _)) in self.global.iter().enumerate() {
            lambda[*r] = sol.global[g];
        }
        self.recover_dynamics(&mut lambda, d, un, v);
        lambda
    }

    /// `S' lambda_R = -(H d + g + J' lambda)_U` stage by stage backwards.
    fn recover_dynamics(&self, lambda: &mut [f64], d: &[f64], un: &[Unknowns], v: &QpValues) {
        let mut r = v.g.to_vec();
        for (i, ri) in r.iter_mut().enumerate() {
            *ri += v.reg * d[i];
        }
        for (e, &(i, j)) in self.hess_pattern.iter().enumerate() {
            r[i] += v.hess[e] * d[j];
            if i != j {
                r[j] += v.hess[e] * d[i];
            }
        }
        for (row, e) in self.row_entries.iter().enumerate() {
            for &(jk, col) in e {
                r[col] += v.jac[jk] * lambda[row];
            }
        }
        for (k, map) in self.stages.iter().enumerate().rev() {
            if map.unknowns.is_empty() {
                continue;
            }
            let rhs = DVector::from_fn(map.unknowns.len(), |i, _| -r[map.unknowns[i]]);
            let lr = un[k].st_lu.solve(&rhs).expect("factorised dynamics rows");
            for (i, (row, _)) in map.dynamics.iter().enumerate() {
                lambda[*row] = lr[i];
                for &(jk, col) in &self.row_entries[*row] {
                    r[col] += v.jac[jk] * lr[i];
                }
            }
        }
    }
}
