#!/usr/bin/env python3
"""Generate golden reference vectors for the robust "minimax-rt" MPC step with an
UNCERTAIN INITIAL STATE (state-estimate ellipsoid), as an S-procedure SDP.

Output (relative to the repository root):
  tests/golden/minimax_rt_xest.json

Same model, weights, Pw, Peta, residual vector and SDP as make_minimax_golden.py
("minimax-rt"), except that the controller only knows the estimate xhat_0:

  x_0 = xhat_0 + e,   e' Pe e <= 1                  (true initial state)
  u_0 = -K xhat_0 + v_0                              (y_0 = xhat_0 = x_0 - e)
  u_j = -K (x_j + eta_j) + v_j            (j >= 1, unchanged)
  x_{j+1} = A x_j + B u_j + w_j           (with the TRUE x_0)
  d = (w_0..w_{N-1}, eta_1..eta_N, e)     (length 4N+2, 2N+1 blocks)
  E = [Q^.5 (y_j - r_j)]_{j=1..N} ++ [R^.5 u_j]_{j=0..N-1} = e0 + Ev v + G d
  minimize gamma over (v, tau >= 0 (2N+1), gamma, s) s.t.
    [[blkdiag(tau_b P_b) - G'G, -G'e(v)], [-e(v)'G, gamma - sum(tau) - s]] >> 0,
    s >= ||e(v)||^2,
    |unom_ji(v)| <= umax - t_ji,  t_ji = sum_b ||P_b^{-1/2} h_ji,b||_2
    (sum over all 2N+1 blocks, including e).

Everything is computed with numpy / scipy / cvxpy only (model helpers, the
minimax-rt affine maps and the minimax-rt SDP are imported from
make_minimax_golden.py in this directory); nothing is read from the Rust code.
Deterministic (fixed RNG seed, no timing in the JSON) and self-checking: aborts
with an AssertionError if a check fails.

Usage:  python3 tools/reference/make_minimax_xest_golden.py [--out DIR] [--only SUBSTR]
"""

import argparse
import json
import os
import sys
import time

import numpy as np
import scipy
import scipy.linalg
import cvxpy as cp

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_minimax_golden as rt  # noqa: E402  (model, helpers, minimax-rt SDP)

SCHEMA_VERSION = 1

Q, R, Q_HALF, R_HALF = rt.Q, rt.R, rt.Q_HALF, rt.R_HALF

ACTIVE_TOL = rt.ACTIVE_TOL              # 1e-6 on the polished solution
ACTIVE_TOL_LOOSE = rt.ACTIVE_TOL_LOOSE  # 1e-5 on the CLARABEL solution
INACTIVE_MARGIN = 1e-4
GAMMA_RTOL = 1e-5
V_ATOL = rt.V_ATOL
V_POLISH_SCS_ATOL = rt.V_POLISH_SCS_ATOL
CERT_RTOL = rt.CERT_RTOL
N_SAMPLES = 2000
N_ASCENT = 40
SEED = 20240613
MAX_BYTES = 1_500_000
CONSISTENCY_RTOL = 1e-5   # gamma_xest(Pe = 1e12 I) vs gamma_rt (observed in the report)

CLARABEL_TOLS = rt.CLARABEL_TOLS
CLARABEL_OPTS = rt.CLARABEL_OPTS
CLARABEL_RAW_TOLS = (1e-8, 3e-8, 1e-7)
CLARABEL_RAW_OPTS = rt.CLARABEL_RAW_OPTS
SCS_OPTS = rt.SCS_OPTS
CVXOPT_TOLS = (1e-9, 1e-8, 1e-7)
CVXOPT_OPTS = rt.CVXOPT_OPTS

SW = rt.SW_NOMINAL          # Pw = diag(1/0.01^2, 1/0.03^2)
SETA = rt.SETA              # Peta = diag(1/0.02^2, 1/0.02^2)
SE_SMALL = (0.05, 0.05)     # Pe = diag(1/0.05^2, 1/0.05^2)
SE_LARGE = (0.2, 0.1)       # Pe = diag(1/0.2^2, 1/0.1^2)
SE_TINY = (1e-6, 1e-6)      # Pe = diag(1e12, 1e12)  (consistency with minimax-rt)


def tolist(A):
    return np.asarray(A, dtype=float).tolist()


# --------------------------------------------------------------------------
# Affine maps  E = e0 + Ev v + G d,   u_j = uc_j + uV_j v + uD_j d
# --------------------------------------------------------------------------

def w_block(j):          # w_j, j = 0..N-1
    return slice(2 * j, 2 * j + 2)


def eta_block(N, j):     # eta_j, j = 1..N
    return slice(2 * N + 2 * (j - 1), 2 * N + 2 * j)


def e_block(N):          # e (initial-state estimation error), last block
    return slice(4 * N, 4 * N + 2)


def build_affine_xest(A, B, K, N, xhat0, refs):
    """Propagate (const, v-part, d-part) of every quantity exactly."""
    nv, nd = 2 * N, 4 * N + 2
    xc, xV, xD = np.array(xhat0, float), np.zeros((2, nv)), np.zeros((2, nd))
    xD[:, e_block(N)] += np.eye(2)            # x_0 = xhat_0 + e
    trk, inp, u_aff = [], [], []
    for j in range(N):
        yc, yV, yD = xc.copy(), xV.copy(), xD.copy()
        if j == 0:
            yD[:, e_block(N)] -= np.eye(2)    # y_0 = xhat_0 = x_0 - e
        else:
            yD[:, eta_block(N, j)] += np.eye(2)
        uc, uV, uD = -K @ yc, -K @ yV, -K @ yD
        uV[:, 2 * j:2 * j + 2] += np.eye(2)
        u_aff.append((uc, uV, uD))
        inp.append((R_HALF @ uc, R_HALF @ uV, R_HALF @ uD))
        xc, xV, xD = A @ xc + B @ uc, A @ xV + B @ uV, A @ xD + B @ uD
        xD[:, w_block(j)] += np.eye(2)
        yD = xD.copy()                        # y_{j+1} = x_{j+1} + eta_{j+1}
        yD[:, eta_block(N, j + 1)] += np.eye(2)
        rj = np.asarray(refs[j], float)
        trk.append((Q_HALF @ (xc - rj), Q_HALF @ xV, Q_HALF @ yD))
    rows = trk + inp
    e0 = np.concatenate([c for c, _, _ in rows])
    Ev = np.vstack([V for _, V, _ in rows])
    G = np.vstack([D for _, _, D in rows])
    return e0, Ev, G, u_aff


def simulate_xest(A, B, K, N, xhat0, refs, v, d):
    """Direct simulation of the stated recurrences (cross-check of G, e, u)."""
    v = v.reshape(N, 2)
    w = [d[w_block(j)] for j in range(N)]
    eta = {j: d[eta_block(N, j)] for j in range(1, N + 1)}
    ee = d[e_block(N)]
    xhat0 = np.array(xhat0, float)
    x = xhat0 + ee
    trk, inp, us = [], [], []
    for j in range(N):
        y = xhat0 if j == 0 else x + eta[j]
        u = -K @ y + v[j]
        us.append(u)
        inp.append(R_HALF @ u)
        x = A @ x + B @ u + w[j]
        trk.append(Q_HALF @ (x + eta[j + 1] - np.asarray(refs[j], float)))
    return np.concatenate(trk + inp), np.array(us)


def block_P(N, Pw, Peta, Pe):
    return [Pw] * N + [Peta] * N + [Pe]


# --------------------------------------------------------------------------
# SDP formulations (as in make_minimax_golden.py, block count = len(Pblocks))
# --------------------------------------------------------------------------

def _input_cons(v, u_aff, t, umax):
    cons = []
    for j, (uc, uV, _) in enumerate(u_aff):
        unom = uc + uV @ v
        cons += [unom <= umax - t[j], -unom <= umax - t[j]]
    return cons


def solve_literal(e0, Ev, G, Pblocks, u_aff, t, umax, solver, opts, scaled=False):
    """The SDP exactly as specified (variables v, tau, gamma, s).
    scaled=True: congruence blkdiag(S, 1), S = blkdiag(P_b^{-1/2}) (P_b -> I,
    G -> G S); the identical problem, better conditioned."""
    N = len(u_aff)
    if scaled:
        S = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pblocks])
        G = G @ S
        Pblocks = [np.eye(2)] * len(Pblocks)
    nb = len(Pblocks)
    nv, nd = 2 * N, 2 * nb
    assert G.shape[1] == nd
    v = cp.Variable(nv)
    tau = cp.Variable(nb, nonneg=True)
    gamma = cp.Variable()
    s = cp.Variable()
    e = e0 + Ev @ v
    T = 0
    for b, P in enumerate(Pblocks):
        Eb = np.zeros((nd, nd))
        Eb[2 * b:2 * b + 2, 2 * b:2 * b + 2] = P
        T = T + tau[b] * Eb
    GtG = G.T @ G
    Gte = cp.reshape(G.T @ e, (nd, 1), order="F")
    corner = cp.reshape(gamma - cp.sum(tau) - s, (1, 1), order="F")
    LMI = cp.bmat([[T - GtG, -Gte], [-Gte.T, corner]])
    cons = [LMI >> 0, cp.sum_squares(e) <= s] + _input_cons(v, u_aff, t, umax)
    prob = cp.Problem(cp.Minimize(gamma), cons)
    t0 = time.perf_counter()
    prob.solve(solver=solver, **opts)
    wall = time.perf_counter() - t0
    assert prob.status == cp.OPTIMAL, (solver, prob.status)
    return dict(gamma=float(gamma.value), v=np.asarray(v.value, float),
                tau=np.asarray(tau.value, float), s=float(s.value),
                wall=wall, iters=prob.solver_stats.num_iters)


def solve_schur_scaled(e0, Ev, G, Pblocks, u_aff, t, umax, solver, opts):
    """Cross-check reformulation: unit-ball coordinates, s eliminated:
      [[diag(tau_b I2), 0, Gt'], [0, gamma - sum tau, e'], [Gt, e, I]] >> 0."""
    N = len(u_aff)
    nb = len(Pblocks)
    nv, nd, ne = 2 * N, 2 * nb, len(e0)
    S = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pblocks])
    Gt = G @ S
    v = cp.Variable(nv)
    tau = cp.Variable(nb, nonneg=True)
    gamma = cp.Variable()
    e = cp.reshape(e0 + Ev @ v, (ne, 1), order="F")
    Dt = cp.diag(cp.vec(cp.vstack([tau, tau]), order="F"))
    corner = cp.reshape(gamma - cp.sum(tau), (1, 1), order="F")
    LMI = cp.bmat([
        [Dt, np.zeros((nd, 1)), Gt.T],
        [np.zeros((1, nd)), corner, e.T],
        [Gt, e, np.eye(ne)]])
    cons = [LMI >> 0] + _input_cons(v, u_aff, t, umax)
    prob = cp.Problem(cp.Minimize(gamma), cons)
    t0 = time.perf_counter()
    prob.solve(solver=solver, **opts)
    wall = time.perf_counter() - t0
    assert prob.status == cp.OPTIMAL, (solver, prob.status)
    return dict(gamma=float(gamma.value), v=np.asarray(v.value, float),
                tau=np.asarray(tau.value, float), wall=wall,
                iters=prob.solver_stats.num_iters)


def solve_cvxopt_ladder(e0, Ev, G, Pblocks, u_aff, t, umax):
    last = None
    for tol in CVXOPT_TOLS:
        opts = dict(CVXOPT_OPTS, abstol=tol, reltol=tol, feastol=tol)
        try:
            r = solve_schur_scaled(e0, Ev, G, Pblocks, u_aff, t, umax, cp.CVXOPT, opts)
            r["tol"] = tol
            return r
        except (cp.error.SolverError, AssertionError) as ex:
            last = ex
    raise AssertionError(("CVXOPT failed at all tolerances", last))


# --------------------------------------------------------------------------
# Newton polish (smooth reformulation f = sum tau + e'e + e'G M^-1 G'e)
# --------------------------------------------------------------------------

def polish(e0, Ev, G, Pblocks, u_aff, t, umax, v_init, tau_init, active):
    """Same as make_minimax_golden.polish, with nb = len(Pblocks) blocks."""
    N = len(u_aff)
    nv, nb = 2 * N, len(Pblocks)
    S = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pblocks])
    Gt = G @ S
    GtG = Gt.T @ Gt
    rows, rhs = [], []
    for j, (uc, uV, _) in enumerate(u_aff):
        for i in range(2):
            if active[j, i]:
                sg = 1.0 if (uc[i] + uV[i] @ v_init) > 0 else -1.0
                rows.append(np.concatenate([sg * uV[i], np.zeros(nb)]))
                rhs.append(umax - t[j, i] - sg * uc[i])
    C = np.array(rows).reshape(len(rows), nv + nb)
    b = np.array(rhs)

    def evaluate(z, need_hess):
        v, tau = z[:nv], z[nv:]
        if np.any(tau <= 0):
            return None
        Mm = np.diag(np.repeat(tau, 2)) - GtG
        try:
            Lc = np.linalg.cholesky(Mm)
        except np.linalg.LinAlgError:
            return None
        e = e0 + Ev @ v
        g = Gt.T @ e
        zz = scipy.linalg.cho_solve((Lc, True), g)
        f = float(np.sum(tau) + e @ e + g @ zz)
        if not need_hess:
            return f
        zb = zz.reshape(nb, 2)
        grad = np.concatenate([2.0 * Ev.T @ (e + Gt @ zz), 1.0 - np.sum(zb**2, axis=1)])
        Minv = scipy.linalg.cho_solve((Lc, True), np.eye(len(g)))
        W = Ev.T @ Gt
        Hvv = 2.0 * (Ev.T @ Ev + W @ Minv @ W.T)
        MEz = np.stack([Minv[:, 2 * c:2 * c + 2] @ zb[c] for c in range(nb)], axis=1)
        Hvt = -2.0 * W @ MEz
        Htt = 2.0 * np.array([[zb[bb] @ MEz[2 * bb:2 * bb + 2, c] for c in range(nb)]
                              for bb in range(nb)])
        H = np.block([[Hvv, Hvt], [Hvt.T, Htt]])
        return f, grad, 0.5 * (H + H.T)

    z = np.concatenate([v_init, tau_init])
    if len(b):
        z = z + np.linalg.lstsq(C, b - C @ z, rcond=None)[0]
    lam = np.zeros(len(b))
    for it in range(100):
        f, grad, H = evaluate(z, True)
        nz = len(z)
        KKT = np.block([[H, C.T], [C, np.zeros((len(b), len(b)))]])
        sol = np.linalg.solve(KKT, np.concatenate([-grad, b - C @ z]))
        dz, lam = sol[:nz], sol[nz:]
        dec = float(-grad @ dz)
        step = 1.0
        while True:
            fn = evaluate(z + step * dz, False)
            if fn is not None and fn <= f - 0.25 * step * dec + 1e-13 * abs(f):
                break
            step *= 0.5
            assert step > 1e-12, "polish line search failed"
        z = z + step * dz
        if np.max(np.abs(step * dz)) <= 1e-13 * max(1.0, np.max(np.abs(z))):
            break
    else:
        raise AssertionError("polish did not converge")
    f, grad, _ = evaluate(z, True)
    kkt_res = float(np.max(np.abs(grad + C.T @ lam))) if len(b) else float(np.max(np.abs(grad)))
    return dict(gamma=f, v=z[:nv], tau=z[nv:], lam=lam, kkt_res=kkt_res, iters=it + 1)


def polish_active_set(e0, Ev, G, Pb, u_aff, t, umax, v, tau, act0, label):
    """Primal active-set loop on top of the Newton polish."""
    N = len(u_aff)
    act_p = act0.copy()
    for _ in range(4 * N):
        pol = polish(e0, Ev, G, Pb, u_aff, t, umax, v, tau, act_p)
        unom_p = np.array([uc + uV @ pol["v"] for (uc, uV, _) in u_aff])
        slack_p = (umax - t) - np.abs(unom_p)
        viol = np.where(~act_p & (slack_p < -1e-12))
        lam_full = np.zeros((N, 2))
        lam_full[act_p] = pol["lam"]
        if len(viol[0]):
            k = np.argmin(slack_p[viol])
            act_p[viol[0][k], viol[1][k]] = True
        elif np.any(lam_full[act_p] < 0):
            jj, ii = np.unravel_index(np.argmin(np.where(act_p, lam_full, np.inf)),
                                      act_p.shape)
            act_p[jj, ii] = False
        else:
            return pol, act_p
    raise AssertionError((label, "polish active-set loop"))


# --------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------

def cases():
    """(label, N, xhat0, refs, umax, se, expect_active, consistency)"""
    base = {
        "x0_0_r_1_0": ((0.0, 0.0), (1.0, 0.0), 30.0, False),
        "x0_08_01_r_1_m03": ((0.8, 0.1), (1.0, -0.3), 30.0, False),
        "x0_0_r_1_0_umax4": ((0.0, 0.0), (1.0, 0.0), 4.0, True),
    }
    sel = [
        (5, "x0_0_r_1_0", "se005", SE_SMALL),
        (5, "x0_0_r_1_0", "se02_01", SE_LARGE),
        (5, "x0_08_01_r_1_m03", "se005", SE_SMALL),
        (5, "x0_08_01_r_1_m03", "se02_01", SE_LARGE),
        (5, "x0_0_r_1_0_umax4", "se005", SE_SMALL),
        (10, "x0_0_r_1_0", "se005", SE_SMALL),
        (10, "x0_08_01_r_1_m03", "se02_01", SE_LARGE),
        (10, "x0_0_r_1_0_umax4", "se005", SE_SMALL),
    ]
    out = []
    for N, name, tag, se in sel:
        x0, r, umax, act = base[name]
        pre = "active" if act else "inactive"
        out.append((f"{pre}_{name}_{tag}_N{N}", N, x0, [r] * N, umax, se, act, None))
    # consistency: negligible ellipsoid; minimax-rt label of the same case
    out.append(("consistency_active_x0_0_r_1_0_umax4_se1e-6_N5", 5, (0.0, 0.0),
                [(1.0, 0.0)] * 5, 4.0, SE_TINY, True, "active_x0_0_r_1_0_umax4_N5"))
    return out


# --------------------------------------------------------------------------
# One case
# --------------------------------------------------------------------------

def run_case(A, B, K, label, N, xhat0, refs, umax, se, expect_active, rt_label,
             rng, rt_golden):
    xhat0 = np.array(xhat0, float)
    refs = [tuple(float(c) for c in r) for r in refs]
    Pw = np.diag([1.0 / SW[0] ** 2, 1.0 / SW[1] ** 2])
    Peta = np.diag([1.0 / SETA[0] ** 2, 1.0 / SETA[1] ** 2])
    Pe = np.diag([1.0 / se[0] ** 2, 1.0 / se[1] ** 2])
    Pb = block_P(N, Pw, Peta, Pe)
    nd = 4 * N + 2
    e0, Ev, G, u_aff = build_affine_xest(A, B, K, N, xhat0, refs)
    assert G.shape == (4 * N, nd) and Ev.shape == (4 * N, 2 * N) and e0.shape == (4 * N,)

    # (1) affine maps vs direct simulation
    for _ in range(5):
        vv = rng.standard_normal(2 * N)
        dd = 0.05 * rng.standard_normal(nd)
        E1, U1 = simulate_xest(A, B, K, N, xhat0, refs, vv, dd)
        E2 = e0 + Ev @ vv + G @ dd
        U2 = np.array([uc + uV @ vv + uD @ dd for (uc, uV, uD) in u_aff])
        assert np.allclose(E1, E2, rtol=1e-12, atol=1e-12), label
        assert np.allclose(U1, U2, rtol=1e-12, atol=1e-12), label
    # (2) the w/eta columns, e0, Ev and the nominal input maps are exactly
    # minimax-rt's (build_affine of make_minimax_golden.py with x0 = xhat0)
    e0_rt, Ev_rt, G_rt, uaff_rt = rt.build_affine(A, B, K, N, xhat0, refs)
    assert np.allclose(e0, e0_rt, rtol=1e-13, atol=1e-13), label
    assert np.allclose(Ev, Ev_rt, rtol=1e-13, atol=1e-13), label
    assert np.allclose(G[:, :4 * N], G_rt, rtol=1e-13, atol=1e-13), label
    # e enters exactly like a perturbation of x0 for j >= 1 (not through u_0):
    # the e-columns are the x0-sensitivity of minimax-rt's e0 minus the u_0 part
    Ge = G[:, e_block(N)]
    assert np.all(Ge[2 * N:2 * N + 2] == 0.0), label      # R^.5 u_0 rows
    for k in range(2):
        dx = np.zeros(2)
        dx[k] = 1.0
        e0p, _, _, _ = rt.build_affine(A, B, K, N, xhat0 + dx, refs)
        # perturbing x0 in minimax-rt also feeds back through u_0 = -K x0:
        # e-column = d e0_rt/d x0 + (effect of cancelling the -K dx in u_0)
        corr = Ev_rt[:, 0:2] @ (K @ dx)                   # v_0 += K dx restores u_0
        assert np.allclose(e0p - e0_rt + corr, Ge[:, k], rtol=1e-10, atol=1e-10), label

    t = rt.tightening(u_aff, Pb)
    t_rt = rt.tightening(uaff_rt, rt.block_P(N, Pw, Peta))
    Se = rt.inv_sqrt_psd(Pe)
    t_e = np.array([[np.linalg.norm(Se @ uD[i, e_block(N)]) for i in range(2)]
                    for (_, _, uD) in u_aff])
    assert np.allclose(t, t_rt + t_e, rtol=1e-13, atol=1e-15), label
    assert np.all(t[0] == 0.0), label           # u_0 sees neither d nor e
    assert np.all(t < umax), (label, "tightening >= umax", t.max(), umax)

    # recorded: CLARABEL, literal formulation (congruence-scaled, same problem)
    sol = None
    for tol in CLARABEL_TOLS:
        opts = dict(CLARABEL_OPTS, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
        try:
            sol = solve_literal(e0, Ev, G, Pb, u_aff, t, umax, cp.CLARABEL, opts,
                                scaled=True)
            sol["tol"] = tol
            break
        except AssertionError:
            pass
    assert sol is not None, (label, "CLARABEL not optimal at any tolerance")
    scs = solve_literal(e0, Ev, G, Pb, u_aff, t, umax, cp.SCS, SCS_OPTS, scaled=True)
    cvo = solve_cvxopt_ladder(e0, Ev, G, Pb, u_aff, t, umax)
    raw = None
    for tol in CLARABEL_RAW_TOLS:
        opts = dict(CLARABEL_RAW_OPTS, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
        try:
            raw = solve_literal(e0, Ev, G, Pb, u_aff, t, umax, cp.CLARABEL, opts)
            raw["tol"] = tol
            break
        except (AssertionError, cp.error.SolverError):
            pass
    # the unscaled LMI (P_e = 1e12) is out of reach of an IPM; required otherwise
    raw_required = max(np.max(P) for P in Pb) < 1e6
    assert raw is not None or not raw_required, (label, "unscaled CLARABEL not optimal")

    gam, v, tau = sol["gamma"], sol["v"], sol["tau"]
    vscale = max(1.0, float(np.max(np.abs(v))))
    others = [("SCS", scs), ("CVXOPT", cvo)] + ([("CLARABEL_unscaled", raw)] if raw else [])
    cross = {}
    for name, o in others:
        rel = abs(o["gamma"] - gam) / abs(gam)
        dv = float(np.max(np.abs(o["v"] - v)))
        assert rel <= GAMMA_RTOL, (label, name, gam, o["gamma"], rel)
        assert dv <= V_ATOL * vscale, (label, name, dv)
        cross[name] = {"gamma": o["gamma"], "gamma_rel_diff": rel, "max_abs_dv": dv,
                       "tol": o.get("tol")}
    if raw is None:
        cross["CLARABEL_unscaled"] = None

    unom = np.array([uc + uV @ v for (uc, uV, _) in u_aff])
    slack = (umax - t) - np.abs(unom)
    assert np.all(slack >= -1e-6), (label, slack.min())
    active = slack <= ACTIVE_TOL_LOOSE

    e = e0 + Ev @ v
    nominal_cost = float(e @ e)
    Es, _ = simulate_xest(A, B, K, N, xhat0, refs, v, np.zeros(nd))
    assert abs(float(Es @ Es) - nominal_cost) <= 1e-10 * max(1.0, nominal_cost)
    assert abs(sol["s"] - nominal_cost) <= 1e-6 * max(1.0, nominal_cost), label
    assert np.all(tau >= -1e-9), label

    # Newton polish (not in the S-procedure hard case)
    _, lam_min_sc, _ = rt.certified_gamma(e, G, Pb, np.maximum(tau, 0.0))
    pol, d_worst, blk, f_worst = None, None, None, None
    if lam_min_sc > 1e-6 * max(1.0, np.max(tau)) and np.all(tau > 1e-6):
        pol, act_p = polish_active_set(e0, Ev, G, Pb, u_aff, t, umax, v, tau,
                                       slack <= ACTIVE_TOL_LOOSE, label)
        assert np.array_equal(act_p, slack <= ACTIVE_TOL_LOOSE), (label, act_p, slack)
        active = act_p
        pol_rel = abs(pol["gamma"] - gam) / gam
        assert pol_rel <= 1e-7, (label, "polish gamma", pol_rel)
        assert float(np.max(np.abs(pol["v"] - v))) <= V_ATOL * vscale, label
        assert pol["kkt_res"] <= 1e-8 * max(1.0, gam), (label, pol["kkt_res"])
        assert np.all(pol["tau"] > 0), label
        assert np.all(pol["lam"] > 1e-6), (label, "degenerate active bound", pol["lam"])
        unom_p = np.array([uc + uV @ pol["v"] for (uc, uV, _) in u_aff])
        slack_p = (umax - t) - np.abs(unom_p)
        assert np.all(np.abs(slack_p[active]) <= 1e-12 * umax), label
        assert np.all(slack_p[~active] > INACTIVE_MARGIN), (label, "borderline inactive")
        assert np.array_equal(active, slack_p <= ACTIVE_TOL), label
        ep = e0 + Ev @ pol["v"]
        gc_p, _, dl_p = rt.certified_gamma(ep, G, Pb, pol["tau"])
        assert dl_p == 0.0 and abs(gc_p - pol["gamma"]) <= 1e-12 * pol["gamma"], label
        Mp = scipy.linalg.block_diag(*[tb * P for tb, P in zip(pol["tau"], Pb)]) - G.T @ G
        Ss = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pb])
        Gs = G @ Ss     # solve in unit-ball coordinates (Pe = 1e12 is badly scaled)
        zw = np.linalg.solve(np.diag(np.repeat(pol["tau"], 2)) - Gs.T @ Gs, Gs.T @ ep)
        d_worst = Ss @ zw
        assert np.allclose(Mp @ d_worst, G.T @ ep, rtol=1e-7,
                           atol=1e-7 * np.max(np.abs(G.T @ ep))), label
        blk = np.array([d_worst[2 * b_:2 * b_ + 2] @ P @ d_worst[2 * b_:2 * b_ + 2]
                        for b_, P in enumerate(Pb)])
        assert np.all(np.abs(blk - 1.0) <= 1e-8), (label, blk)
        f_worst = float(np.sum((ep + G @ d_worst) ** 2))
        assert abs(f_worst - pol["gamma"]) <= 1e-9 * pol["gamma"], (label, f_worst)
        dv_scs = float(np.max(np.abs(scs["v"] - pol["v"])))
        assert dv_scs <= V_POLISH_SCS_ATOL * vscale, (label, "SCS vs polished", dv_scs)
        cross["SCS"]["max_abs_dv_vs_polished"] = dv_scs
        cross["CVXOPT"]["max_abs_dv_vs_polished"] = float(np.max(np.abs(cvo["v"] - pol["v"])))
        cross["CLARABEL_max_abs_dv_vs_polished"] = float(np.max(np.abs(v - pol["v"])))
        cross["CLARABEL_gamma_rel_diff_vs_polished"] = pol_rel
    else:
        assert np.all(slack[~active] > INACTIVE_MARGIN), (label, "borderline inactive")

    # certificate for CLARABEL's (v, tau)
    gcert, lam_min, cdelta = rt.certified_gamma(e, G, Pb, np.maximum(tau, 0.0))
    assert lam_min > -1e-7 * max(1.0, np.max(tau)), (label, lam_min)
    assert abs(gcert - gam) <= 1e-6 * gam, (label, gcert, gam)
    # 2000 admissible d (incl. e; half with every block on its boundary)
    D = rt.sample_d(rng, Pb, N_SAMPLES)
    vals = np.sum((e[None, :] + D @ G.T) ** 2, axis=1)
    max_ratio = float(np.max(vals) / gam)
    assert max_ratio <= 1 + CERT_RTOL, (label, max_ratio)
    # robust input bounds along the samples (CLARABEL's v and, if any, polished v)
    for vv in [v] + ([pol["v"]] if pol is not None else []):
        Umax = 0.0
        for (uc, uV, uD) in u_aff:
            Umax = max(Umax, float(np.max(np.abs(uc + uV @ vv + D @ uD.T))))
        assert Umax <= umax + 1e-6, (label, "sampled input exceeds umax", Umax)
    # a few samples re-checked by direct simulation
    for k in (0, 1, N_SAMPLES - 1):
        Ek, _ = simulate_xest(A, B, K, N, xhat0, refs, v, D[k])
        assert abs(float(Ek @ Ek) - vals[k]) <= 1e-9 * max(1.0, vals[k]), label
    asc, _ = rt.ascent_worst(rng, e, G, Pb, N_ASCENT)
    asc_ratio = asc / gam
    assert asc_ratio <= 1 + 1e-6, (label, asc_ratio)

    if expect_active:
        assert active.any(), (label, "expected an active robust input bound")
    else:
        assert not active.any(), (label, "unexpected active bound")
    inactive_margin = float(slack[~active].min()) if (~active).any() else None

    V = v.reshape(N, 2)
    u0 = -K @ xhat0 + V[0]
    assert np.allclose(u0, unom[0], rtol=0, atol=1e-12)

    # comparison with minimax-rt (same xhat0 as x0, Pw, Peta; no e block)
    compare = None
    if rt_label is not None:
        rt_case, _ = rt.run_case(A, B, K, rt_label, N, tuple(xhat0), refs, umax, SW,
                                 expect_active, np.random.default_rng(rt.SEED))
        g_rt = rt_case["gamma"]
        g_rt_p = rt_case["polished"]["gamma"] if rt_case["polished"] else None
        rel = abs(gam - g_rt) / g_rt
        assert rel <= CONSISTENCY_RTOL, (label, gam, g_rt, rel)
        compare = {"rt_label": rt_label, "gamma_rt": g_rt, "gamma_rt_polished": g_rt_p,
                   "gamma_rt_golden_file": rt_golden.get(rt_label),
                   "gamma_rel_diff": rel,
                   "u0_rt": rt_case["u0"],
                   "u0_rt_polished": rt_case["polished"]["u0"] if rt_case["polished"] else None}
        if pol is not None and g_rt_p is not None:
            # enlarging the uncertainty set can only increase the exact optimum
            assert pol["gamma"] >= g_rt_p * (1 - 1e-12), (label, pol["gamma"], g_rt_p)
            compare["gamma_polished_rel_diff"] = (pol["gamma"] - g_rt_p) / g_rt_p
            compare["u0_polished_max_abs_diff"] = float(np.max(np.abs(
                np.array(rt_case["polished"]["u0"]) - (-K @ xhat0 + pol["v"][:2]))))
        if rt_golden.get(rt_label) is not None:
            assert abs(rt_golden[rt_label] - g_rt) <= 1e-9 * g_rt, (label, "rt golden drift")

    if pol is not None:
        Vp = pol["v"].reshape(N, 2)
        polished = {
            "gamma": pol["gamma"],
            "v": tolist(Vp),
            "u0": (-K @ xhat0 + Vp[0]).tolist(),
            "tau": pol["tau"].tolist(),
            "nominal_cost": float(np.sum((e0 + Ev @ pol["v"]) ** 2)),
            "kkt_residual": pol["kkt_res"],
            "multipliers_active": pol["lam"].tolist(),
            "newton_iters": pol["iters"],
            "d_worst": d_worst.tolist(),
            "d_worst_block_values": blk.tolist(),
            "d_worst_cost": f_worst,
        }
    else:
        polished = None

    case = {
        "label": label,
        "N": N,
        "umax": umax,
        "x0hat": xhat0.tolist(),
        "r": [list(r) for r in refs],
        "sw": list(SW), "seta": list(SETA), "se": list(se),
        "Pw": tolist(Pw), "Peta": tolist(Peta), "Pe": tolist(Pe),
        "A": tolist(A), "B": tolist(B), "K": tolist(K),
        "G": tolist(G),
        "e0": e0.tolist(),
        "Ev": tolist(Ev),
        "t": tolist(t),
        "t_e": tolist(t_e),
        "gamma": gam,
        "v": tolist(V),
        "u0": u0.tolist(),
        "unom": tolist(unom),
        "tau": tau.tolist(),
        "s": sol["s"],
        "nominal_cost": nominal_cost,
        "active": active.tolist(),
        "any_active": bool(active.any()),
        "min_inactive_slack": inactive_margin,
        "status": "optimal",
        "solver": "CLARABEL",
        "solver_tol": sol["tol"],
        "polished": polished,
        "crosscheck": cross,
        "certificate": {
            "gamma_certified": gcert,
            "gamma_certified_rel_diff": abs(gcert - gam) / gam,
            "lambda_min_M_scaled": lam_min,
            "certificate_tau_delta": cdelta,
            "hard_case": pol is None,
            "n_samples": N_SAMPLES,
            "sample_max_ratio": max_ratio,
            "ascent_max_ratio": asc_ratio,
        },
        "compare_rt": compare,
    }
    timing = {k: (d_["wall"], d_["iters"]) for k, d_ in
              (("CLARABEL", sol), ("SCS", scs), ("CVXOPT", cvo), ("CLARABEL_unscaled", raw))
              if d_ is not None}
    return case, timing


def generator_info():
    info = rt.generator_info()
    info["script"] = "tools/reference/make_minimax_xest_golden.py"
    return info


DESCRIPTION = (
    "Robust minimax MPC step ('minimax-rt') with an uncertain initial state "
    "(state-estimate ellipsoid), S-procedure SDP. Model/weights/Pw/Peta as "
    "minimax_rt.json: wheelchair M=50 Iw=0.05 Iv=2 r=0.2 l=0.10 c=0.05, ZOH dt=0.1; "
    "Q=diag(125,15), R=diag(0.55,0.15); K = LQR gain. True x_0 = x0hat + e, "
    "e'Pe e<=1. u_0 = -K x0hat + v_0 (y_0 = x0hat); y_j = x_j+eta_j, "
    "u_j = -K y_j + v_j (j>=1); x_{j+1}=A x_j+B u_j+w_j with the true x_0. "
    "d=(w_0..w_{N-1},eta_1..eta_N,e) (4N+2, 2N+1 blocks), Pw=diag(1/sw^2), "
    "Peta=diag(1/seta^2), Pe=diag(1/se^2). E=[Q^.5(y_j-r_j)]_{j=1..N} ++ "
    "[R^.5 u_j]_{j=0..N-1} = e0 + Ev v + G d (G 4N x (4N+2); G[:, :4N], e0, Ev "
    "identical to minimax-rt with x0 = x0hat). min gamma s.t. "
    "[[blkdiag(tau_b P_b)-G'G, -G'e(v)],[-e(v)'G, gamma-sum(tau)-s]] PSD, "
    "s>=||e(v)||^2, tau>=0 (2N+1, d block order, last = e), "
    "|unom_j[i]| <= umax - t[j][i], t[j][i] = sum_b ||P_b^{-1/2} h_{ji,b}|| over "
    "all 2N+1 blocks; t_e = the e-block term alone. u0 = -K x0hat + v[0]. "
    "Top level: CLARABEL (tol 1e-9, congruence-scaled LMI, identical problem); "
    "'polished': Newton/KKT refinement (v to ~1e-8, gamma to ~1e-12) with the "
    "worst-case d_worst, null in the S-procedure hard case. active[j][i]: bound "
    "active at the exact optimum. crosscheck: SCS (eps 1e-10), CVXOPT (Schur "
    "form), CLARABEL on the unscaled LMI (null where Pe=1e12). compare_rt "
    "(consistency case, Pe=1e12 I): gamma of the ordinary minimax-rt SDP for "
    "the same case computed with make_minimax_golden.run_case. Matrices "
    "row-major nested lists.")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    default_out = os.path.normpath(os.path.join(here, "..", "..", "tests", "golden"))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=default_out)
    ap.add_argument("--only", default=None, help="substring filter on case labels (debug)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for s in ("CLARABEL", "SCS", "CVXOPT"):
        assert s in cp.installed_solvers(), f"{s} solver is required"

    (a1, a2, b1, b2), Ac, Bc = rt.wheelchair_continuous()
    A, B = rt.zoh(Ac, Bc, rt.DT)
    K, P = rt.lqr_gain(A, B, Q, R)

    rt_golden = {}
    rt_path = os.path.join(default_out, "minimax_rt.json")
    if os.path.exists(rt_path):
        with open(rt_path) as f:
            rt_golden = {c["label"]: c["gamma"] for c in json.load(f)["cases"]}

    rng = np.random.default_rng(SEED)
    out_cases = []
    for (label, N, x0, refs, umax, se, act, rt_label) in cases():
        if args.only and args.only not in label:
            continue
        t0 = time.perf_counter()
        c, tm = run_case(A, B, K, label, N, x0, refs, umax, se, act, rt_label,
                         rng, rt_golden)
        out_cases.append(c)
        cc, ce = c["crosscheck"], c["certificate"]
        raw = cc["CLARABEL_unscaled"]
        print(f"{label:<48} N={N:<2} umax={umax:<4} gamma={c['gamma']:.10g} "
              f"pol={'-' if c['polished'] is None else format(c['polished']['gamma'], '.12g')} "
              f"nom={c['nominal_cost']:.6g} active={int(np.sum(c['active']))} "
              f"tmax={max(map(max, c['t'])):.3f} te_max={max(map(max, c['t_e'])):.3g} "
              f"tau_e={c['tau'][-1]:.4g} "
              f"dg_scs={cc['SCS']['gamma_rel_diff']:.1e} "
              f"dg_cvx={cc['CVXOPT']['gamma_rel_diff']:.1e} "
              f"dg_raw={'-' if raw is None else format(raw['gamma_rel_diff'], '.1e')} "
              f"ratio={ce['sample_max_ratio']:.4f}/{ce['ascent_max_ratio']:.6f} "
              f"u0={c['u0']}", flush=True)
        if c["compare_rt"] is not None:
            print(f"      compare_rt: {c['compare_rt']}", flush=True)
        print("      times [s] (wall / iters): " + "; ".join(
            f"{k} {w:.2f}/{it}" for k, (w, it) in tm.items())
            + f"; case total {time.perf_counter() - t0:.1f}", flush=True)

    obj = {
        "schema_version": SCHEMA_VERSION,
        "description": DESCRIPTION,
        "generator": generator_info(),
        "model": {"M": rt.M, "Iw": rt.IW, "Iv": rt.IV, "r": rt.R_WHEEL, "l": rt.L_AXLE,
                  "c": rt.C_FRICTION, "dt": rt.DT, "a1": a1, "a2": a2, "b1": b1, "b2": b2,
                  "A": tolist(A), "B": tolist(B), "Q": tolist(Q), "R": tolist(R),
                  "K": tolist(K), "P_dare": tolist(P)},
        "tolerances": {"active": ACTIVE_TOL, "active_loose": ACTIVE_TOL_LOOSE,
                       "inactive_margin": INACTIVE_MARGIN, "gamma_rtol": GAMMA_RTOL,
                       "v_atol": V_ATOL, "cert_rtol": CERT_RTOL,
                       "consistency_rtol": CONSISTENCY_RTOL},
        "cases": out_cases,
    }
    path = os.path.join(args.out, "minimax_rt_xest.json")
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, allow_nan=False)
        f.write("\n")
    size = os.path.getsize(path)
    assert size < MAX_BYTES, (path, size)
    print(f"wrote {path} ({size} bytes, {len(out_cases)} cases)")
    print("all cross-checks passed")


if __name__ == "__main__":
    main()
