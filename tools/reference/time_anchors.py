#!/usr/bin/env python3
"""Time the Python anchors of the MPC solvers on the same problems as the Rust benchmarks.

Nothing here feeds a golden file: it only measures. The problems are the reference scripts' own
(imported, not re-derived):

  minimax-rt     make_minimax_golden.py, case inactive_x0_08_01_r_1_m03 (x0 = (0.8, 0.1),
                 r = (1, -0.3), u_max = 30) at N = 10 and N = 20: the S-procedure SDP through
                 cvxpy with Clarabel (the script's literal, congruence-scaled form) and with
                 CVXOPT (its Schur-complement form).
  minimax-exact  make_minimax_exact_golden.py, case inactive_x0_0_r_1_0 at N = 10: the
                 disturbance-feedback SDP (PSD side 8N + 1) through cvxpy with Clarabel and CVXOPT.
  Youla          make_youla_golden.py's RMPC0 (eq. 20) and RMPC1 (eq. 22) at n_Q = 10 (the
                 script's own problem at n_Q = 3, its NQ set to 10; with --youla only): the
                 side-88 bounded-real-lemma LMI through cvxpy with Clarabel, the first solve in
                 the script's start coordinates and one re-solve in the coordinates of the first
                 solve's X1 and S (two solves, as the Rust synthesis takes); wall time of both.
  nominal QP     make_golden.py's condensed QP (x0 = (0.8, 0.1), r = (1, -0.3), u_max = 30,
                 N = 10), solved by OSQP directly (no cvxpy), cold and warm-started from the
                 previous solution with a slightly different x0 (the MPC's use), and by Clarabel
                 directly.

Reported: the median over the repetitions of the solver's own solve time and of the wall time
(cvxpy's canonicalisation included), in ms, as one Markdown table on stdout. The Rust side's
figures come from `cargo bench -p stack-mpc --bench minimax` on the same machine;
docs/studies/minimax.md reports the ratios.

Usage:  python3 tools/reference/time_anchors.py [--reps 5] [--quick] [--youla [--youla-nq 10]]
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np
import scipy.sparse as sp
import cvxpy as cp

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import make_minimax_golden as rt  # noqa: E402
import make_minimax_exact_golden as ex  # noqa: E402
import make_golden as nom  # noqa: E402


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def rt_problem(N):
    (_, Ac, Bc) = rt.wheelchair_continuous()
    A, B = rt.zoh(Ac, Bc, rt.DT)
    K, _ = rt.lqr_gain(A, B, rt.Q, rt.R)
    x0 = np.array([0.8, 0.1])
    refs = [(1.0, -0.3)] * N
    sw = rt.SW_NOMINAL
    Pw = np.diag([1.0 / sw[0] ** 2, 1.0 / sw[1] ** 2])
    Peta = np.diag([1.0 / rt.SETA[0] ** 2, 1.0 / rt.SETA[1] ** 2])
    Pb = rt.block_P(N, Pw, Peta)
    e0, Ev, G, u_aff = rt.build_affine(A, B, K, N, x0, refs)
    t = rt.tightening(u_aff, Pb)
    return (e0, Ev, G, Pb, u_aff, t, 30.0), (A, B, K)


def time_rt(N, reps):
    args, _ = rt_problem(N)
    rows = []
    cl = [rt.solve_literal(*args, cp.CLARABEL, dict(rt.CLARABEL_OPTS), scaled=True)
          for _ in range(reps)]
    rows.append((f"minimax-rt, N = {N}", "cvxpy + Clarabel", cl))
    cvo = [rt.solve_cvxopt_ladder(*args) for _ in range(reps)]
    rows.append((f"minimax-rt, N = {N}", "cvxpy + CVXOPT", cvo))
    return rows


def time_exact(N, reps):
    (_, Ac, Bc) = rt.wheelchair_continuous()
    A, B = rt.zoh(Ac, Bc, rt.DT)
    x0 = np.array([0.0, 0.0])
    refs = [(1.0, 0.0)] * N
    Pw = np.diag([1.0 / ex.SW[0] ** 2, 1.0 / ex.SW[1] ** 2])
    Peta = np.diag([1.0 / ex.SETA[0] ** 2, 1.0 / ex.SETA[1] ** 2])
    Pb = rt.block_P(N, Pw, Peta)
    e0, Ev, G0, Gzeta, H = ex.build_maps(A, B, N, x0, refs)
    args = (e0, Ev, G0, H, Gzeta, Pb, 30.0)
    rows = []
    cl = [ex.solve_sdp(*args, cp.CLARABEL, dict(ex.CLARABEL_OPTS)) for _ in range(reps)]
    rows.append((f"minimax-exact, N = {N}", "cvxpy + Clarabel", cl))
    cvo = []
    for _ in range(reps):
        for tol in ex.CVXOPT_TOLS:
            try:
                opts = dict(ex.CVXOPT_OPTS, abstol=tol, reltol=tol, feastol=tol)
                cvo.append(ex.solve_sdp(*args, cp.CVXOPT, opts, form="permuted"))
                break
            except (cp.error.SolverError, AssertionError):
                pass
    rows.append((f"minimax-exact, N = {N}", "cvxpy + CVXOPT", cvo))
    return rows


def time_youla(nq):
    import make_youla_golden as yg  # imports control and slycot: only with --youla

    yg.NQ = nq
    design = os.path.normpath(os.path.join(HERE, "..", "..", "tests", "golden", "arm_design.json"))
    p = yg.load_design(design)
    rows = []
    for label, outs, coeffs in (("RMPC0", ["u"], (1.0,)), ("RMPC1", ["u", "y"], yg.C_OBJ)):
        bls = [yg.blocks(p, o) for o in outs]
        coords = [yg.init_coords(bl, p["ts"]) for bl in bls]
        wall = 0.0
        for it in range(2):
            t = time.time()
            r = yg.solve(bls, coeffs, coords, "CLARABEL", f"{label} n_Q = {nq} solve {it}")
            wall += time.time() - t
            coords = [(T1 @ yg.sqrtm_sym(X1)[0], T2 @ np.linalg.inv(yg.sqrtm_sym(S)[0]))
                      for (T1, T2), (X1, S) in zip(coords, r["X"])]
        hv = yg.verify(p, r["theta"], outs)
        yg.log(f"  {label}: gammas {r['gammas']}, verified H-inf {hv}, two solves {wall:.1f} s")
        rows.append((f"Youla {label}, n_Q = {nq} (two solves)", "cvxpy + Clarabel, side-88 LMI",
                     [{"wall": wall, "solve_time": None}]))
    return rows


def time_nominal(N, reps):
    import osqp
    import clarabel

    _, Ac, Bc = nom.wheelchair_continuous(nom.M, nom.IW, nom.IV, nom.R_WHEEL,
                                          nom.NOMINAL_L, nom.NOMINAL_C)
    A, B = nom.zoh(Ac, Bc, nom.NOMINAL_DT)
    umax = 30.0
    refs = [(1.0, -0.3)] * N

    def data(x0):
        H, g, *_ = nom.condensed(A, B, nom.Q, nom.R, N, np.array(x0), refs)
        return 0.5 * (H + H.T), g

    H, g = data((0.8, 0.1))
    n = H.shape[0]
    P = sp.csc_matrix(np.triu(H))
    Aeye = sp.identity(n, format="csc")
    lo, hi = -umax * np.ones(n), umax * np.ones(n)
    states = [(0.8 + 0.001 * (i % 7), 0.1) for i in range(max(reps, 2) * 20)]
    qs = [data(x)[1] for x in states]

    def osqp_solver():
        s = osqp.OSQP()
        s.setup(P, g, Aeye, lo, hi, verbose=False, eps_abs=1e-8, eps_rel=1e-8,
                polishing=False, warm_starting=True)
        return s

    rows = []
    cold, warm = [], []
    for q in qs:
        s = osqp_solver()
        s.update(q=q)
        t0 = time.perf_counter()
        r = s.solve()
        cold.append(dict(solve_time=r.info.solve_time, wall=time.perf_counter() - t0))
    s = osqp_solver()
    s.solve()
    for q in qs:
        s.update(q=q)
        t0 = time.perf_counter()
        r = s.solve()
        warm.append(dict(solve_time=r.info.solve_time, wall=time.perf_counter() - t0))
    rows.append((f"nominal QP, N = {N}", "OSQP (direct), cold", cold))
    rows.append((f"nominal QP, N = {N}", "OSQP (direct), warm", warm))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    Acl = sp.vstack([Aeye, -Aeye], format="csc")
    bcl = np.concatenate([hi, -lo])
    cones = [clarabel.NonnegativeConeT(2 * n)]
    cl = []
    for q in qs:
        solver = clarabel.DefaultSolver(P, q, Acl, bcl, cones, settings)
        t0 = time.perf_counter()
        r = solver.solve()
        cl.append(dict(solve_time=r.solve_time, wall=time.perf_counter() - t0))
    rows.append((f"nominal QP, N = {N}", "Clarabel (direct)", cl))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one repetition, no N = 20")
    ap.add_argument("--youla", action="store_true",
                    help="only the Youla syntheses (minutes; needs control and slycot)")
    ap.add_argument("--youla-nq", type=int, default=10)
    a = ap.parse_args()
    if a.youla:
        print_rows(time_youla(a.youla_nq))
        return
    reps = 1 if a.quick else a.reps
    rows = []
    rows += time_nominal(10, reps)
    rows += time_rt(10, reps)
    if not a.quick:
        rows += time_rt(20, max(1, reps // 2))
    rows += time_exact(10, max(1, reps // 2))
    print_rows(rows)


def print_rows(rows):
    print("| problem | anchor | runs | median solver time | median wall (incl. cvxpy) |")
    print("|---|---|---|---|---|")
    for prob, anchor, runs in rows:
        st = median([r["solve_time"] for r in runs if r.get("solve_time") is not None])
        wall = median([r["wall"] for r in runs])
        st_text = "n/a" if st != st else f"{st * 1e3:.3f} ms"
        print(f"| {prob} | {anchor} | {len(runs)} | {st_text} | {wall * 1e3:.3f} ms |")


if __name__ == "__main__":
    main()
