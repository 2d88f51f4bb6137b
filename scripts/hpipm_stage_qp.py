#!/usr/bin/env python3
"""HPIPM (through CasADi's conic('hpipm')) on a QP our structured QP solves.

A reference script, not project code. Export a QP first:

    EXPORT=/tmp/b1_last.json cargo run --release --example stage_qp_bench -- B1 hs 100 20

(the last QP of an SQP run on B1, Hermite-Simpson N = 100, in stage form
with its stage equalities eliminated: per stage the Hessian H over
z = (s, u), q, [A B], c, the inequality rows D with bounds; global rows).
Then

    pip install casadi numpy
    python3 scripts/hpipm_stage_qp.py /tmp/b1_last.json [repeats] [mode] [tol]

prints HPIPM's time per QP (best of `repeats` calls, CasADi's conversion
of the data included) and its
iterations (HPIPM's `mode`: speed, balance or robust, default robust;
residual tolerances `tol`, default 1e-10; status 0: solved, 1: iteration
limit, 2: minimum step) beside ours from the export (our interior point alone, best of
the example's repeats, on the same machine). A global row must have all
its terms on one stage (B1's final state: the last stage); it becomes one
of that stage's general constraints. The solutions are compared (max
norm of the difference of the stage variables, relative to max(1, |z|)).
"""

import json
import sys
import time

import casadi as ca
import numpy as np

INF = 1e8  # what CasADi's hpipm interface puts for an infinite bound


def bound(v, default):
    return default if v is None else max(min(v, INF), -INF)


def stage_rows(qp):
    """Per stage: the general constraint rows (D plus the global rows on it)."""
    rows = [[(np.array(r), bound(lo, -INF), bound(hi, INF))
             for r, lo, hi in zip(s["D"], s["lo"], s["hi"])] for s in qp["stages"]]
    for g in qp["global"]:
        stages = {t["stage"] for t in g["terms"]}
        if len(stages) != 1:
            sys.exit("a global row spans stages: not an OCP QP for HPIPM")
        k = stages.pop()
        a = sum(np.array(t["a"]) for t in g["terms"])
        rows[k].append((a, bound(g["lo"], -INF), bound(g["hi"], INF)))
    return rows


def build(qp):
    """The QP in CasADi's order: variables [z_0 z_1 ...], constraints
    [dynamics_0 rows_0 dynamics_1 rows_1 ...]."""
    st = qp["stages"]
    rows = stage_rows(qp)
    off = np.cumsum([0] + [s["ns"] + s["nu"] for s in st])
    hr, hc, hv, ar, ac, av = [], [], [], [], [], []
    g = np.concatenate([np.array(s["q"], float) for s in st])
    lba, uba = [], []
    r = 0
    for k, s in enumerate(st):
        n = s["ns"] + s["nu"]
        h = np.array(s["H"]).reshape(n, n)
        for i in range(n):
            for j in range(n):
                hr.append(off[k] + i)
                hc.append(off[k] + j)
                hv.append(h[i, j])
        if k + 1 < len(st):
            ab = np.array(s["AB"]).reshape(-1, n)
            for i in range(ab.shape[0]):
                for j in range(n):
                    ar.append(r + i)
                    ac.append(off[k] + j)
                    av.append(ab[i, j])
                ar.append(r + i)
                ac.append(off[k + 1] + i)
                av.append(-1.0)
                lba.append(-s["c"][i])
                uba.append(-s["c"][i])
            r += ab.shape[0]
        for a, lo, hi in rows[k]:
            for j in range(n):
                ar.append(r)
                ac.append(off[k] + j)
                av.append(a[j])
            lba.append(lo)
            uba.append(hi)
            r += 1
    nv = off[-1]
    H = ca.DM.triplet(hr, hc, ca.DM(hv), nv, nv)
    A = ca.DM.triplet(ar, ac, ca.DM(av), r, nv)
    dims = {
        "N": len(st) - 1,
        "nx": [s["ns"] for s in st],
        "nu": [s["nu"] for s in st],
        "ng": [len(x) for x in rows],
    }
    return H, A, g, np.array(lba), np.array(uba), dims, off


def main():
    path = sys.argv[1]
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    qp = json.load(open(path))
    H, A, g, lba, uba, dims, off = build(qp)
    opts = dict(dims)
    mode = sys.argv[3] if len(sys.argv) > 3 else "robust"
    tol = float(sys.argv[4]) if len(sys.argv) > 4 else 1e-10
    opts["hpipm"] = {"mode": mode, "iter_max": 100, "res_g_max": tol,
                     "res_b_max": tol, "res_d_max": tol, "res_m_max": tol}
    opts["error_on_fail"] = False
    solver = ca.conic("s", "hpipm", {"h": H.sparsity(), "a": A.sparsity()}, opts)
    nv = H.shape[0]
    args = dict(h=H, g=g, a=A, lba=lba, uba=uba, lbx=-INF * np.ones(nv), ubx=INF * np.ones(nv))
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        sol = solver(**args)
        best = min(best, time.perf_counter() - t)
    st = solver.stats()
    z = np.array(sol["x"]).ravel()
    print(f"{path}: {nv} variables, {A.shape[0]} rows, N = {dims['N']}")
    print(f"  HPIPM (CasADi conic, mode {mode}): {best * 1e3:.3f} ms per QP "
          f"{st.get('iter_count')} iterations, "
          f"status {st.get('return_status')}")
    print(f"  ours (the export's, interior point alone): {qp['ours_ms']:.3f} ms, "
          f"{qp['ours_iterations']} iterations")
    if "ours_z" in qp:
        ours = np.array(qp["ours_z"])
        print(f"  |z_hpipm - z_ours| / max(1, |z|) = "
              f"{np.abs(z - ours).max() / max(1.0, np.abs(ours).max()):.1e}")


if __name__ == "__main__":
    main()
