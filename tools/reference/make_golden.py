#!/usr/bin/env python3
"""Generate independent golden reference vectors for the Rust control stack.

Outputs (relative to the repository root):
  tests/golden/wheelchair_zoh.json   -- wheelchair model + ZOH discretisation
  tests/golden/nominal_mpc_qp.json   -- condensed linear MPC QP solutions

Everything here is computed with numpy / scipy / cvxpy only; nothing is read
from the Rust code, so the vectors are an independent reference.  The script
is deterministic (no random numbers) and self-checking: it aborts with an
AssertionError if any cross-check fails.

Usage:  python3 tools/reference/make_golden.py [--out DIR]
"""

import math
import os
import sys

import numpy as np
import scipy
import scipy.linalg
import cvxpy as cp

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402  (paths, JSON writer, wheelchair model, ZOH)
from common import (out_dir_parser, tolist, wheelchair_continuous,  # noqa: E402
                    write_json, zoh)

SCHEMA_VERSION = 1
MAX_BYTES = 200_000

# --------------------------------------------------------------------------
# 1) Wheelchair model
# --------------------------------------------------------------------------

M, IW, IV, R_WHEEL = 100.0, 0.05, 10.0, 0.2
LC_CASES = [(0.10, 0.05), (0.08, 0.03), (0.12, 0.07), (0.08, 0.07), (0.12, 0.03)]
DT_CASES = [0.1, 0.02, 0.001]
NOMINAL_L, NOMINAL_C, NOMINAL_DT = 0.10, 0.05, 0.1


def zoh_expm(Ac, Bc, dt):
    """Cross-check: exponential of the augmented matrix [[A, B], [0, 0]]."""
    n, m = Bc.shape
    Maug = np.zeros((n + m, n + m))
    Maug[:n, :n] = Ac
    Maug[:n, n:] = Bc
    E = scipy.linalg.expm(Maug * dt)
    return E[:n, :n], E[:n, n:]


def zoh_diag_closed_form(a, Bc, dt):
    """Cross-check for diagonal A: Ad = e^{a dt}, Bd_i = (e^{a_i dt}-1)/a_i * B_i."""
    Ad = np.diag(np.exp(np.asarray(a) * dt))
    # expm1 for accuracy; (e^{a dt}-1)/a -> dt as a -> 0
    g = np.array([math.expm1(ai * dt) / ai if ai != 0.0 else dt for ai in a])
    Bd = g[:, None] * Bc
    return Ad, Bd


def make_wheelchair_json():
    cases = []
    for (l, c) in LC_CASES:
        for dt in DT_CASES:
            (a1, a2, b1, b2), Ac, Bc = wheelchair_continuous(M, IW, IV, R_WHEEL, l, c)
            Ad, Bd = zoh(Ac, Bc, dt)
            Ad2, Bd2 = zoh_expm(Ac, Bc, dt)
            Ad3, Bd3 = zoh_diag_closed_form([a1, a2], Bc, dt)
            for X, Y in ((Ad, Ad2), (Bd, Bd2), (Ad, Ad3), (Bd, Bd3)):
                assert np.allclose(X, Y, rtol=1e-12, atol=1e-15), (l, c, dt, X, Y)
            cases.append({
                "label": f"l{l:.2f}_c{c:.2f}_dt{dt:g}",
                "kind": "wheelchair",
                "params": {"M": M, "Iw": IW, "Iv": IV, "r": R_WHEEL,
                           "l": l, "c": c},
                "dt": dt,
                "a1": a1, "a2": a2, "b1": b1, "b2": b2,
                "Ac": tolist(Ac), "Bc": tolist(Bc),
                "Ad": tolist(Ad), "Bd": tolist(Bd),
            })
    # generic non-diagonal case
    Ac = np.array([[-0.5, 1.0], [-2.0, -0.3]])
    Bc = np.array([[0.0, 1.0], [1.0, 0.5]])
    dt = 0.1
    Ad, Bd = zoh(Ac, Bc, dt)
    Ad2, Bd2 = zoh_expm(Ac, Bc, dt)
    assert np.allclose(Ad, Ad2, rtol=1e-12, atol=1e-15)
    assert np.allclose(Bd, Bd2, rtol=1e-12, atol=1e-15)
    # Bd = (integral_0^dt e^{A s} ds) B = A^{-1}(Ad - I) B  (A invertible)
    Bd4 = np.linalg.solve(Ac, (Ad - np.eye(2)) @ Bc)
    assert np.allclose(Bd, Bd4, rtol=1e-11, atol=1e-14)
    cases.append({
        "label": "generic",
        "kind": "generic",
        "params": None,
        "dt": dt,
        "a1": None, "a2": None, "b1": None, "b2": None,
        "Ac": tolist(Ac), "Bc": tolist(Bc),
        "Ad": tolist(Ad), "Bd": tolist(Bd),
    })
    return {
        "schema_version": SCHEMA_VERSION,
        "description": (
            "Wheelchair model xdot = Ac x + Bc u, x=(v,omega), u=(u_r,u_l); "
            "Ac=[[a1,0],[0,a2]], Bc=[[b1,b1],[b2,-b2]], "
            "a1=-2c/(M r^2+2Iw), a2=-2c l^2/(Iv r^2+2Iw l^2), "
            "b1=r/(M r^2+2Iw), b2=r l/(Iv r^2+2Iw l^2). "
            "Ad,Bd = ZOH via scipy.signal.cont2discrete(method='zoh'). "
            "Matrices row-major nested lists."),
        "generator": generator_info(),
        "cases": cases,
    }


# --------------------------------------------------------------------------
# 2) Condensed nominal MPC QP
# --------------------------------------------------------------------------

Q = np.diag([125.0, 15.0])
R = np.diag([0.55, 0.15])
ACTIVE_TOL = 1e-6
AGREE_TOL = 1e-6


def prediction_matrices(A, B, N):
    """X = Sx x0 + Su U, X = [x_1; ...; x_N], U = [u_0; ...; u_{N-1}]."""
    n, m = B.shape
    Sx = np.zeros((N * n, n))
    Su = np.zeros((N * n, N * m))
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    for j in range(N):              # row block j  <-> x_{j+1}
        Sx[j*n:(j+1)*n, :] = powers[j + 1]
        for k in range(j + 1):      # u_k contributes A^{j-k} B
            Su[j*n:(j+1)*n, k*m:(k+1)*m] = powers[j - k] @ B
    return Sx, Su


def condensed(A, B, Q, R, N, x0, refs):
    """J(U) = 0.5 U' H U + g' U + c  (exactly equal to the stated objective)."""
    n, m = B.shape
    Sx, Su = prediction_matrices(A, B, N)
    Qbar = np.kron(np.eye(N), Q)
    Rbar = np.kron(np.eye(N), R)
    rvec = np.concatenate([np.asarray(r, float) for r in refs])
    e0 = Sx @ x0 - rvec            # free-response tracking error
    H = 2.0 * (Su.T @ Qbar @ Su + Rbar)
    H = 0.5 * (H + H.T)
    g = 2.0 * Su.T @ Qbar @ e0
    c = float(e0 @ Qbar @ e0)
    return H, g, c, Sx, Su


def objective_value(A, B, Q, R, x0, refs, U):
    """Stated objective by direct simulation (no condensing)."""
    x = np.array(x0, float)
    J = 0.0
    for j, u in enumerate(U):
        u = np.asarray(u, float)
        J += float(u @ R @ u)
        x = A @ x + B @ u
        e = x - np.asarray(refs[j], float)
        J += float(e @ Q @ e)
    return J


def solve_cvxpy(A, B, Q, R, N, x0, refs, umax, solver, **opts):
    """Non-condensed (sparse) formulation in cvxpy: independent of condense()."""
    n, m = B.shape
    X = cp.Variable((n, N + 1))
    U = cp.Variable((m, N))
    cons = [X[:, 0] == x0]
    obj = 0
    for j in range(N):
        cons += [X[:, j + 1] == A @ X[:, j] + B @ U[:, j]]
        cons += [U[:, j] <= umax, U[:, j] >= -umax]
        obj += cp.quad_form(X[:, j + 1] - refs[j], Q) + cp.quad_form(U[:, j], R)
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=solver, **opts)
    assert prob.status == cp.OPTIMAL, (solver, prob.status)
    return np.asarray(U.value).T.copy(), float(prob.value)


def solve_active_set_exact(H, g, umax):
    """Third cross-check: primal active-set method on the condensed box QP,
    solved with dense linear algebra (finite, exact up to round-off)."""
    nv = len(g)
    lo, hi = -umax * np.ones(nv), umax * np.ones(nv)
    fixed = {}                      # index -> bound value
    for _ in range(10 * nv + 10):
        free = [i for i in range(nv) if i not in fixed]
        z = np.zeros(nv)
        for i, v in fixed.items():
            z[i] = v
        if free:
            fr = np.array(free)
            fx = np.array(sorted(fixed), dtype=int)
            rhs = -g[fr] - (H[np.ix_(fr, fx)] @ z[fx] if len(fx) else 0.0)
            z_free = np.linalg.solve(H[np.ix_(fr, fr)], rhs)
            # if infeasible, step to the first violated bound and fix it
            viol = [(i, zi) for i, zi in zip(free, z_free) if zi > hi[i] or zi < lo[i]]
            if viol:
                # fix the most violated one (simple, terminates for small QPs)
                i, zi = max(viol, key=lambda t: max(t[1] - hi[t[0]], lo[t[0]] - t[1]))
                fixed[i] = hi[i] if zi > hi[i] else lo[i]
                continue
            z[fr] = z_free
        grad = H @ z + g
        # multipliers: at upper bound need grad <= 0, at lower bound grad >= 0
        bad = [i for i, v in fixed.items()
               if (v == hi[i] and grad[i] > 1e-12) or (v == lo[i] and grad[i] < -1e-12)]
        if not bad:
            return z
        i = max(bad, key=lambda k: abs(grad[k]))
        del fixed[i]
    raise RuntimeError("active-set did not converge")


def mpc_cases():
    cases = []
    base = [
        ("inactive_x0_0_r_1_0", (0.0, 0.0), (1.0, 0.0), 30.0),
        ("inactive_x0_08_01_r_1_m03", (0.8, 0.1), (1.0, -0.3), 30.0),
        ("active_x0_0_r_1_0_umax5", (0.0, 0.0), (1.0, 0.0), 5.0),
        # NB: the brief labelled this one "active", but with umax=8 the
        # optimum stays strictly inside the box (max |u| ~ 3.8 at N=10), so
        # it is labelled neutrally; the umax=1.5 variant below is active.
        ("x0_1_0_r_1_12_umax8", (1.0, 0.0), (1.0, 1.2), 8.0),
        ("active_x0_1_0_r_1_12_umax1.5", (1.0, 0.0), (1.0, 1.2), 1.5),
    ]
    for N in (3, 5, 10):
        for name, x0, r, umax in base:
            cases.append((f"{name}_N{N}", N, x0, [r] * N, umax))
    for N in (5, 10):
        refs = [(1.0, 0.5 * math.sin(0.3 * j)) for j in range(1, N + 1)]
        cases.append((f"timevarying_sin_N{N}", N, (0.0, 0.0), refs, 30.0))
    cases.append(("regulate_x0_05_m02_umax2_N5", 5, (0.5, -0.2), [(0.0, 0.0)] * 5, 2.0))
    return cases


def make_mpc_json():
    _, Ac, Bc = wheelchair_continuous(M, IW, IV, R_WHEEL, NOMINAL_L, NOMINAL_C)
    A, B = zoh(Ac, Bc, NOMINAL_DT)
    have_clarabel = "CLARABEL" in cp.installed_solvers()
    assert have_clarabel, "CLARABEL solver is required (pip install clarabel)"
    out_cases = []
    for (label, N, x0, refs, umax) in mpc_cases():
        x0 = np.array(x0, float)
        refs = [tuple(float(v) for v in r) for r in refs]
        # reference solution: CLARABEL, tight tolerances
        U_cl, val_cl = solve_cvxpy(
            A, B, Q, R, N, x0, refs, umax, cp.CLARABEL,
            tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12,
            tol_ktratio=1e-10, max_iter=500)
        # cross-check 1: OSQP, tight tolerances + polishing
        U_os, val_os = solve_cvxpy(
            A, B, Q, R, N, x0, refs, umax, cp.OSQP,
            eps_abs=1e-11, eps_rel=1e-11, max_iter=400000, polishing=True)
        # cross-check 2: exact active-set on the condensed QP (numpy only)
        H, g, c, Sx, Su = condensed(A, B, Q, R, N, x0, refs)
        U_as = solve_active_set_exact(H, g, umax).reshape(N, 2)

        J_cl = objective_value(A, B, Q, R, x0, refs, U_cl)
        J_os = objective_value(A, B, Q, R, x0, refs, U_os)
        J_as = objective_value(A, B, Q, R, x0, refs, U_as)
        u = U_cl.reshape(-1)
        J_cond = float(0.5 * u @ H @ u + g @ u + c)

        scale = max(1.0, float(np.max(np.abs(U_cl))))
        d_os = float(np.max(np.abs(U_cl - U_os)))
        d_as = float(np.max(np.abs(U_cl - U_as)))
        assert d_os <= AGREE_TOL * scale, (label, "clarabel vs osqp", d_os)
        assert d_as <= AGREE_TOL * scale, (label, "clarabel vs active-set", d_as)
        Jscale = max(1.0, abs(J_cl))
        assert abs(J_cl - val_cl) <= 1e-7 * Jscale, (label, J_cl, val_cl)
        assert abs(J_cl - J_os) <= AGREE_TOL * Jscale, (label, J_cl, J_os)
        assert abs(J_cl - J_as) <= AGREE_TOL * Jscale, (label, J_cl, J_as)
        assert abs(J_cl - J_cond) <= 1e-9 * Jscale, (label, J_cl, J_cond)
        # feasibility of the recorded solution
        assert np.all(np.abs(U_cl) <= umax + 1e-7), label

        # KKT of the condensed box QP at the recorded U, and strict
        # complementarity so the "active" flags are not borderline
        act_flat = np.abs(u) >= umax - ACTIVE_TOL
        grad = H @ u + g
        assert np.all(np.abs(grad[~act_flat]) <= 1e-6 * max(1.0, np.abs(g).max())), label
        assert np.all(-np.sign(u[act_flat]) * grad[act_flat] > 1e-6), (label, "degenerate active")
        assert np.all(umax - np.abs(u[~act_flat]) > 1e-4), (label, "borderline inactive")

        # predicted states x_1..x_N
        X = []
        x = x0.copy()
        for j in range(N):
            x = A @ x + B @ U_cl[j]
            X.append(x.tolist())
        active = (np.abs(U_cl) >= umax - ACTIVE_TOL)
        out_cases.append({
            "label": label,
            "N": N,
            "umax": umax,
            "x0": x0.tolist(),
            "r": [list(r) for r in refs],
            "A": tolist(A), "B": tolist(B), "Q": tolist(Q), "R": tolist(R),
            "U": U_cl.tolist(),
            "cost": J_cl,
            "active": active.tolist(),
            "any_active": bool(active.any()),
            "X": X,
            "condensed": {"H": tolist(H), "g": g.tolist(), "c": c},
            "crosscheck": {
                "solver": "CLARABEL",
                "solver_reported_cost": val_cl,
                "max_abs_dU_vs_osqp": d_os,
                "max_abs_dU_vs_active_set": d_as,
                "U_active_set": U_as.tolist(),
                "cost_active_set": J_as,
            },
        })
    return {
        "schema_version": SCHEMA_VERSION,
        "description": (
            "Condensed nominal MPC QP: minimize sum_{j=1..N} (x_j-r_j)'Q(x_j-r_j) "
            "+ sum_{j=0..N-1} u_j'R u_j s.t. x_{j+1}=A x_j+B u_j, |u_j[i]|<=umax. "
            "A,B = scipy ZOH of wheelchair model l=0.10 c=0.05 dt=0.1. "
            "r[j] is the reference for x_{j+1}; U[j]=u_j=[u_r,u_l]; X[j]=x_{j+1}. "
            "cost = objective as written incl. constants. "
            "active[j][i] = |U[j][i]| >= umax-1e-6. "
            "condensed: J(U)=0.5 U'HU + g'U + c with U stacked [u_0;u_1;...]. "
            "U recorded from CLARABEL (tight tol); cross-checked vs OSQP and an "
            "exact dense active-set solve to 1e-6."),
        "generator": generator_info(),
        "nominal": {"l": NOMINAL_L, "c": NOMINAL_C, "dt": NOMINAL_DT,
                    "params": {"M": M, "Iw": IW, "Iv": IV, "r": R_WHEEL}},
        "cases": out_cases,
    }


# --------------------------------------------------------------------------

def generator_info():
    return common.generator_info("tools/reference/make_golden.py", "cvxpy", "clarabel", "osqp")


def main():
    args = out_dir_parser(__doc__).parse_args()
    os.makedirs(args.out, exist_ok=True)

    wz = make_wheelchair_json()
    p1 = os.path.join(args.out, "wheelchair_zoh.json")
    s1 = write_json(p1, wz, MAX_BYTES)

    mq = make_mpc_json()
    p2 = os.path.join(args.out, "nominal_mpc_qp.json")
    s2 = write_json(p2, mq, MAX_BYTES)

    print(f"wrote {p1} ({s1} bytes, {len(wz['cases'])} cases)")
    for cs in wz["cases"]:
        print(f"  {cs['label']:<22} Ad={cs['Ad']} Bd={cs['Bd']}")
    print(f"wrote {p2} ({s2} bytes, {len(mq['cases'])} cases)")
    for cs in mq["cases"]:
        na = sum(sum(row) for row in cs["active"])
        cc = cs["crosscheck"]
        print(f"  {cs['label']:<34} N={cs['N']:<2} umax={cs['umax']:<4} "
              f"cost={cs['cost']:.10g} active={na}/{2*cs['N']} "
              f"dU_osqp={cc['max_abs_dU_vs_osqp']:.1e} "
              f"dU_as={cc['max_abs_dU_vs_active_set']:.1e} "
              f"U0={cs['U'][0]}")
    print("all cross-checks passed")


if __name__ == "__main__":
    main()
