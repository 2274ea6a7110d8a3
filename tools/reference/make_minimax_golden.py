#!/usr/bin/env python3
"""Generate golden reference vectors for the robust "minimax-rt" MPC step (SDP).

Output (relative to the repository root):
  tests/golden/minimax_rt.json

Everything here is computed with numpy / scipy / cvxpy only; nothing is read
from the Rust code.  The script is deterministic (fixed RNG seed, no timing
information in the JSON) and self-checking: it aborts with an AssertionError
if any cross-check fails.

Problem (see tools/reference/README.md, "Robust minimax MPC step", for the full definition):
  x_{j+1} = A x_j + B u_j + w_j,  y_0 = x_0,  y_j = x_j + eta_j (j>=1),
  u_j = -K y_j + v_j,   d = (w_0..w_{N-1}, eta_1..eta_N),
  w_j' Pw w_j <= 1,  eta_j' Peta eta_j <= 1,
  E = [Q^.5 (y_j - r_j)]_{j=1..N} ++ [R^.5 u_j]_{j=0..N-1} = e(v) + G d,
  e(v) = e0 + Ev v,
  minimize gamma over (v, tau >= 0, gamma, s) s.t.
    [[blkdiag(tau_i P_i) - G'G, -G'e(v)], [-e(v)'G, gamma - sum(tau) - s]] >> 0,
    s >= ||e(v)||^2,
    |unom_ji(v)| <= umax - t_ji,  t_ji = sum_b ||P_b^{-1/2} h_ji,b||_2.

Usage:  python3 tools/reference/make_minimax_golden.py [--out DIR]
"""

import json
import math
import os
import sys
import time

import numpy as np
import scipy
import scipy.linalg
import cvxpy as cp

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402  (paths, JSON writer, wheelchair model, ZOH)
from common import tolist  # noqa: E402,F401  (also used as rt.tolist)

SCHEMA_VERSION = 1

# --------------------------------------------------------------------------
# Model (parameters as specified for the minimax reference; NB these differ
# from the M=100/Iv=10 values used by make_golden.py)
# --------------------------------------------------------------------------

M, IW, IV, R_WHEEL, L_AXLE, C_FRICTION = 50.0, 0.05, 2.0, 0.2, 0.10, 0.05
DT = 0.1
Q = np.diag([125.0, 15.0])
R = np.diag([0.55, 0.15])
Q_HALF = np.diag(np.sqrt(np.diag(Q)))
R_HALF = np.diag(np.sqrt(np.diag(R)))

ACTIVE_TOL = 1e-6        # active flag: |unom| >= umax - t - ACTIVE_TOL
ACTIVE_TOL_LOOSE = 1e-5  # same test on the CLARABEL (IPM, tol 1e-9) solution
GAMMA_RTOL = 1e-5        # required gamma agreement between solvers
V_ATOL = 2e-3            # required max |dv| between IPM solutions (x max(1,|v|max));
                         # v is ill-determined by gamma (flat directions), the IPMs
                         # at tol ~1e-9 give v to ~1e-5..7e-4 only
V_POLISH_SCS_ATOL = 1e-6 # SCS (eps 1e-10) vs Newton-polished v
CERT_RTOL = 1e-7         # sampled ||e+Gd||^2 <= gamma (1 + CERT_RTOL)
N_SAMPLES = 2000
N_ASCENT = 40            # extra local-ascent starts (tightness info only)
SEED = 20240611
MAX_BYTES = 1_500_000

CLARABEL_TOLS = (1e-9, 3e-9, 1e-8)   # first one reported 'optimal' is used
CLARABEL_OPTS = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9,
                     tol_ktratio=1e-8, max_iter=500)
CLARABEL_RAW_TOLS = (1e-8, 3e-8, 1e-7)
CLARABEL_RAW_OPTS = dict(tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8,
                         tol_ktratio=1e-7, max_iter=500)
SCS_OPTS = dict(eps_abs=1e-10, eps_rel=1e-10, max_iters=2_000_000,
                acceleration_lookback=0)
CVXOPT_TOLS = (1e-9, 1e-8, 1e-7)
CVXOPT_OPTS = dict(abstol=1e-9, reltol=1e-9, feastol=1e-9, max_iters=200)


def wheelchair_continuous():
    return common.wheelchair_continuous(M, IW, IV, R_WHEEL, L_AXLE, C_FRICTION)


def zoh(Ac, Bc, dt):
    Ad, Bd = common.zoh(Ac, Bc, dt)
    # cross-check with the closed form for diagonal Ac
    a = np.diag(Ac)
    g = np.array([math.expm1(ai * dt) / ai for ai in a])
    assert np.allclose(Ad, np.diag(np.exp(a * dt)), rtol=1e-12, atol=1e-15)
    assert np.allclose(Bd, g[:, None] * Bc, rtol=1e-12, atol=1e-15)
    return Ad, Bd


def lqr_gain(A, B, Q, R):
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    # DARE residual and closed-loop stability
    res = A.T @ P @ A - P - A.T @ P @ B @ K + Q
    assert np.max(np.abs(res)) <= 1e-9 * max(1.0, np.max(np.abs(P))), res
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0
    return K, P


# --------------------------------------------------------------------------
# Affine maps  E = e0 + Ev v + G d,   u_j = uc_j + uV_j v + uD_j d
# --------------------------------------------------------------------------

def w_block(j):          # w_j, j = 0..N-1
    return slice(2 * j, 2 * j + 2)


def eta_block(N, j):     # eta_j, j = 1..N
    return slice(2 * N + 2 * (j - 1), 2 * N + 2 * j)


def e_block(N):          # e (initial-state estimation error), last block (xest only)
    return slice(4 * N, 4 * N + 2)


def build_affine(A, B, K, N, x0, refs, uncertain_x0=False):
    """Propagate (const, v-part, d-part) of every quantity exactly.
    uncertain_x0=True (make_minimax_xest_golden.py): x0 is only the estimate,
    the true x_0 = x0 + e with e the last d block (d has 4N+2 entries), and
    y_0 = x0 = x_0 - e."""
    nv, nd = 2 * N, 4 * N + (2 if uncertain_x0 else 0)
    xc, xV, xD = np.array(x0, float), np.zeros((2, nv)), np.zeros((2, nd))
    if uncertain_x0:
        xD[:, e_block(N)] += np.eye(2)            # x_0 = xhat_0 + e
    trk, inp = [], []                 # (c, V, D) triples
    u_aff = []
    for j in range(N):
        yc, yV, yD = xc.copy(), xV.copy(), xD.copy()
        if j == 0:
            if uncertain_x0:
                yD[:, e_block(N)] -= np.eye(2)    # y_0 = xhat_0 = x_0 - e
        else:
            yD[:, eta_block(N, j)] += np.eye(2)
        uc, uV, uD = -K @ yc, -K @ yV, -K @ yD
        uV[:, 2 * j:2 * j + 2] += np.eye(2)
        u_aff.append((uc, uV, uD))
        inp.append((R_HALF @ uc, R_HALF @ uV, R_HALF @ uD))
        xc, xV, xD = A @ xc + B @ uc, A @ xV + B @ uV, A @ xD + B @ uD
        xD[:, w_block(j)] += np.eye(2)
        # y_{j+1} = x_{j+1} + eta_{j+1}
        yD = xD.copy()
        yD[:, eta_block(N, j + 1)] += np.eye(2)
        rj = np.asarray(refs[j], float)
        trk.append((Q_HALF @ (xc - rj), Q_HALF @ xV, Q_HALF @ yD))
    rows = trk + inp
    e0 = np.concatenate([c for c, _, _ in rows])
    Ev = np.vstack([V for _, V, _ in rows])
    G = np.vstack([D for _, _, D in rows])
    return e0, Ev, G, u_aff


def simulate_E(A, B, K, N, x0, refs, v, d, uncertain_x0=False, inputs=False):
    """Direct simulation of the stated recurrences (cross-check of G, e);
    uncertain_x0 as for build_affine; inputs=True: also return the inputs u_j."""
    v = v.reshape(N, 2)
    w = [d[w_block(j)] for j in range(N)]
    eta = {j: d[eta_block(N, j)] for j in range(1, N + 1)}
    x0 = np.array(x0, float)
    x = x0 + d[e_block(N)] if uncertain_x0 else x0
    trk, inp, us = [], [], []
    for j in range(N):
        y = x0 if j == 0 else x + eta[j]
        u = -K @ y + v[j]
        us.append(u)
        inp.append(R_HALF @ u)
        x = A @ x + B @ u + w[j]
        trk.append(Q_HALF @ (x + eta[j + 1] - np.asarray(refs[j], float)))
    E = np.concatenate(trk + inp)
    return (E, np.array(us)) if inputs else E


def block_P(N, Pw, Peta):
    return [Pw] * N + [Peta] * N


def inv_sqrt_psd(P):
    lam, U = np.linalg.eigh(P)
    assert np.all(lam > 0)
    return (U / np.sqrt(lam)) @ U.T


def tightening(u_aff, Pblocks):
    """t_ji = sum_b ||P_b^{-1/2} h_ji,b||_2 (exact worst case of h'd)."""
    N = len(u_aff)
    S = [inv_sqrt_psd(P) for P in Pblocks]
    t = np.zeros((N, 2))
    for j, (_, _, uD) in enumerate(u_aff):
        for i in range(2):
            h = uD[i]
            t[j, i] = sum(np.linalg.norm(S[b] @ h[2 * b:2 * b + 2])
                          for b in range(len(Pblocks)))
    return t


# --------------------------------------------------------------------------
# SDP formulations
# --------------------------------------------------------------------------

def input_cons(v, u_aff, t, umax):
    """The robust input bounds |unom_j(v)| <= umax - t_j (unom_j = uc_j + uV_j v)."""
    cons = []
    for j, (uc, uV, _) in enumerate(u_aff):
        unom = uc + uV @ v
        cons += [unom <= umax - t[j], -unom <= umax - t[j]]
    return cons


def minimize_gamma(gamma, cons, solver, opts):
    """Solve min gamma s.t. cons, assert 'optimal', return the solver
    statistics dict(wall, solve_time, iters)."""
    prob = cp.Problem(cp.Minimize(gamma), cons)
    t0 = time.perf_counter()
    prob.solve(solver=solver, **opts)
    wall = time.perf_counter() - t0
    assert prob.status == cp.OPTIMAL, (solver, prob.status)
    return dict(wall=wall, solve_time=prob.solver_stats.solve_time,
                iters=prob.solver_stats.num_iters)


def solve_literal(e0, Ev, G, Pblocks, u_aff, t, umax, solver, opts, scaled=False):
    """The SDP exactly as specified (variables v, tau, gamma, s); one tau per
    2x2 block of Pblocks (make_minimax_xest_golden.py adds a block).

    scaled=True applies the congruence blkdiag(S, 1), S = blkdiag(P_b^{-1/2}),
    to the LMI, i.e. P_b -> I and G -> G S.  This is the *same* problem (same
    feasible set in (v, tau, gamma, s), same optimum), only better conditioned
    numerically (P_b has entries up to 1.1e5)."""
    N = len(u_aff)
    if scaled:
        S = scipy.linalg.block_diag(*[inv_sqrt_psd(P) for P in Pblocks])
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
    cons = [LMI >> 0, cp.sum_squares(e) <= s] + input_cons(v, u_aff, t, umax)
    stats = minimize_gamma(gamma, cons, solver, opts)
    return dict(gamma=float(gamma.value), v=np.asarray(v.value, float),
                tau=np.asarray(tau.value, float), s=float(s.value), **stats)


def solve_schur_scaled(e0, Ev, G, Pblocks, u_aff, t, umax, solver, opts):
    """Equivalent reformulation (different conic form, used as cross-check):
    scaled disturbances dt_b = P_b^{1/2} d_b (unit balls), Gt = G S, and s
    eliminated by a Schur complement:
      [[diag(tau_b I2), 0, Gt'], [0, gamma - sum tau, e'], [Gt, e, I]] >> 0.
    """
    N = len(u_aff)
    nb = len(Pblocks)
    nv, nd, ne = 2 * N, 2 * nb, len(e0)
    S = scipy.linalg.block_diag(*[inv_sqrt_psd(P) for P in Pblocks])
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
    cons = [LMI >> 0] + input_cons(v, u_aff, t, umax)
    stats = minimize_gamma(gamma, cons, solver, opts)
    return dict(gamma=float(gamma.value), v=np.asarray(v.value, float),
                tau=np.asarray(tau.value, float), **stats)


def solve_cvxopt_ladder(e0, Ev, G, Pblocks, u_aff, t, umax):
    """CVXOPT (through cvxpy) sometimes stops with 'failed' at very tight
    tolerances; try a deterministic ladder of tolerances and record which
    one succeeded."""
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


def solve_clarabel_ladder(e0, Ev, G, Pblocks, u_aff, t, umax, tols, base_opts,
                          scaled, errors=(AssertionError,)):
    """solve_literal with CLARABEL at the first tolerance of tols (gap and
    feasibility) that reports 'optimal' (recorded under "tol"); None if none does."""
    for tol in tols:
        opts = dict(base_opts, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol)
        try:
            sol = solve_literal(e0, Ev, G, Pblocks, u_aff, t, umax, cp.CLARABEL, opts,
                                scaled=scaled)
            sol["tol"] = tol
            return sol
        except errors:
            pass
    return None


# --------------------------------------------------------------------------
# Newton polish of the SDP optimum (smooth reformulation)
# --------------------------------------------------------------------------

def polish(e0, Ev, G, Pblocks, u_aff, t, umax, v_init, tau_init, active):
    """For fixed (v, tau) with M = blkdiag(tau_b P_b) - G'G > 0 the smallest
    feasible gamma is  f(v,tau) = sum tau + e'e + e'G M^{-1} G'e, which is
    jointly convex and smooth (matrix-fractional function).  So the SDP is
    min f s.t. the linear robust input bounds.  With the active set taken from
    the SDP solution (all tau_b > 0 checked) this is an equality-constrained
    smooth convex problem: solve its KKT system by damped Newton to ~1e-12.
    Works in unit-ball coordinates (P_b -> I, G -> G S), tau is invariant.
    One tau per 2x2 block of Pblocks."""
    N = len(u_aff)
    nv, nb = 2 * N, len(Pblocks)
    S = scipy.linalg.block_diag(*[inv_sqrt_psd(P) for P in Pblocks])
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
        W = Ev.T @ Gt                                   # nv x nd
        Hvv = 2.0 * (Ev.T @ Ev + W @ Minv @ W.T)
        # Minv @ E_c z : column c = Minv[:, 2c:2c+2] @ zb[c]
        MEz = np.stack([Minv[:, 2 * c:2 * c + 2] @ zb[c] for c in range(nb)], axis=1)
        Hvt = -2.0 * W @ MEz
        Htt = 2.0 * np.array([[zb[bb] @ MEz[2 * bb:2 * bb + 2, c] for c in range(nb)]
                              for bb in range(nb)])
        H = np.block([[Hvv, Hvt], [Hvt.T, Htt]])
        return f, grad, 0.5 * (H + H.T)

    z = np.concatenate([v_init, tau_init])
    # project the start onto the active constraints (tiny correction)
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
    return dict(gamma=f, v=z[:nv], tau=z[nv:], lam=lam, kkt_res=kkt_res,
                iters=it + 1)


def polish_active_set(e0, Ev, G, Pb, u_aff, t, umax, v, tau, act0, label):
    """Primal active-set loop on top of the Newton polish, started from the
    flags act0 (CLARABEL's, loose tolerance: an IPM leaves active slacks
    ~1e-6): add the most violated bound, drop one with a negative multiplier.
    Returns (polish result, exact active set)."""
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


def check_polished(label, pol, act_p, slack, gam, v, vscale, e0, Ev, G, Pb, u_aff, t,
                   umax):
    """Checks of the polished optimum against CLARABEL's (gamma, v, slack):
    same active set (loose flags), gamma to 1e-7, v to V_ATOL, KKT, strictly
    positive tau and multipliers, active bounds exact, inactive ones not
    borderline, its certificate exact.  Returns (pol_rel, slack_p, ep):
    the relative gamma difference, the polished slacks and residual."""
    # the exact active set must match CLARABEL's flags (loose tolerance)
    assert np.array_equal(act_p, slack <= ACTIVE_TOL_LOOSE), (label, act_p, slack)
    pol_rel = abs(pol["gamma"] - gam) / gam
    pol_dv = float(np.max(np.abs(pol["v"] - v)))
    assert pol_rel <= 1e-7, (label, "polish gamma", pol_rel)
    assert pol_dv <= V_ATOL * vscale, (label, "polish v", pol_dv)
    assert pol["kkt_res"] <= 1e-8 * max(1.0, gam), (label, pol["kkt_res"])
    assert np.all(pol["tau"] > 0), label
    assert np.all(pol["lam"] > 1e-6), (label, "degenerate active bound", pol["lam"])
    unom_p = np.array([uc + uV @ pol["v"] for (uc, uV, _) in u_aff])
    slack_p = (umax - t) - np.abs(unom_p)
    assert np.all(np.abs(slack_p[act_p]) <= 1e-12 * umax), label
    assert np.all(slack_p[~act_p] > 1e-4), (label, "borderline inactive (polished)")
    ep = e0 + Ev @ pol["v"]
    gc_p, _, dl_p = certified_gamma(ep, G, Pb, pol["tau"])
    assert dl_p == 0.0 and abs(gc_p - pol["gamma"]) <= 1e-12 * pol["gamma"], label
    return pol_rel, slack_p, ep


def check_worst_case(label, d_worst, ep, G, Pb, pol, scs_v, vscale):
    """The worst case d_worst of the polished optimum has every block on its
    ellipsoid boundary and ||ep + G d_worst||^2 = gamma (the S-procedure is
    lossless); SCS's v agrees with the polished one.
    Returns (block values, cost at d_worst, max |v_SCS - v_polished|)."""
    blk = np.array([d_worst[2 * b_:2 * b_ + 2] @ P @ d_worst[2 * b_:2 * b_ + 2]
                    for b_, P in enumerate(Pb)])
    assert np.all(np.abs(blk - 1.0) <= 1e-8), (label, blk)
    f_worst = float(np.sum((ep + G @ d_worst) ** 2))
    assert abs(f_worst - pol["gamma"]) <= 1e-9 * pol["gamma"], (label, f_worst)
    dv_scs = float(np.max(np.abs(scs_v - pol["v"])))
    assert dv_scs <= V_POLISH_SCS_ATOL * vscale, (label, "SCS vs polished", dv_scs)
    return blk, f_worst, dv_scs


# --------------------------------------------------------------------------
# Certificate checks
# --------------------------------------------------------------------------

def certified_gamma(e, G, Pblocks, tau):
    """Exact certificate for the recorded (v*, tau*): with
    M(tau) = blkdiag(tau_b P_b) - G'G > 0 the smallest gamma making the LMI PSD
    is  sum tau + e'e + e'G M^{-1} G'e.  Computed in unit-ball coordinates
    (congruence with S = blkdiag(P_b^{-1/2}); tau is invariant).  If M(tau*)
    is singular / marginally indefinite (S-procedure 'hard case', happens at
    the optimum) tau is raised by a tiny delta so that M > 0; the result is
    then a rigorous bound for (v*, tau* + delta).
    Returns (gamma_cert, lambda_min(M scaled at tau*), delta)."""
    S = scipy.linalg.block_diag(*[inv_sqrt_psd(P) for P in Pblocks])
    Gt = G @ S
    Ms = np.diag(np.repeat(tau, 2)) - Gt.T @ Gt
    lam_min = float(np.linalg.eigvalsh(Ms).min())
    delta = 0.0 if lam_min > 1e-7 * max(1.0, np.max(tau)) else \
        max(0.0, -lam_min) + 1e-8 * max(1.0, np.max(tau))
    Md = Ms + delta * np.eye(len(Ms))
    g = Gt.T @ e
    Lc = np.linalg.cholesky(Md)
    gam = float(np.sum(tau) + delta * len(tau) + e @ e
                + g @ scipy.linalg.cho_solve((Lc, True), g))
    return gam, lam_min, delta


def sample_d(rng, Pblocks, n):
    """Admissible d: half the samples with every block on its ellipsoid
    boundary, half uniform inside each ellipse (2-d: radius sqrt(U))."""
    S = [inv_sqrt_psd(P) for P in Pblocks]
    nb = len(Pblocks)
    out = np.zeros((n, 2 * nb))
    for k in range(n):
        z = rng.standard_normal((nb, 2))
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        if k >= n // 2:
            z *= np.sqrt(rng.uniform(size=(nb, 1)))
        out[k] = np.concatenate([S[b] @ z[b] for b in range(nb)])
    return out


def ascent_worst(rng, e, G, Pblocks, n_starts, iters=300):
    """Monotone local ascent of the convex f(d)=||e+Gd||^2 over the product of
    ellipsoids (maximise the linearisation block-wise; gives a lower bound on
    the true worst case, i.e. a measure of S-procedure conservatism)."""
    S = [inv_sqrt_psd(P) for P in Pblocks]
    nb = len(Pblocks)
    best = 0.0
    best_d = None
    for _ in range(n_starts):
        d = sample_d(rng, Pblocks, 1)[0]
        f = float(np.sum((e + G @ d) ** 2))
        for _ in range(iters):
            grad = 2.0 * G.T @ (e + G @ d)
            dn = np.zeros_like(d)
            for b in range(nb):
                gb = S[b] @ grad[2 * b:2 * b + 2]        # grad in unit-ball coords
                nrm = np.linalg.norm(gb)
                dn[2 * b:2 * b + 2] = S[b] @ (gb / nrm) if nrm > 0 else d[2 * b:2 * b + 2]
            fn = float(np.sum((e + G @ dn) ** 2))
            if fn <= f * (1 + 1e-15):
                break
            d, f = dn, fn
        if f > best:
            best, best_d = f, d
    return best, best_d


def certificate_checks(label, rng, e, G, Pblocks, tau, gam, n_samples=N_SAMPLES,
                       n_ascent=N_ASCENT, cert_rtol=CERT_RTOL):
    """The checks of a recorded solution (residual e, disturbance map G, tau)
    against its gamma: the exact certificate within 1e-6 relative, n_samples
    admissible d (sample_d) with ||e+Gd||^2 <= gamma (1 + cert_rtol), local
    ascent (n_ascent starts) <= gamma (1 + 1e-6): CLARABEL's gamma is up to
    ~1e-7 below the exact optimum and the ascent finds the exact worst case.
    Returns (gamma_cert, lambda_min, tau_delta, D, vals, max_ratio, asc_ratio)."""
    gcert, lam_min, cdelta = certified_gamma(e, G, Pblocks, np.maximum(tau, 0.0))
    assert lam_min > -1e-7 * max(1.0, np.max(tau)), (label, lam_min)
    assert abs(gcert - gam) <= 1e-6 * gam, (label, gcert, gam)
    D = sample_d(rng, Pblocks, n_samples)
    vals = np.sum((e[None, :] + D @ G.T) ** 2, axis=1)
    max_ratio = float(np.max(vals) / gam)
    assert max_ratio <= 1 + cert_rtol, (label, max_ratio)
    asc, _ = ascent_worst(rng, e, G, Pblocks, n_ascent)
    asc_ratio = asc / gam
    assert asc_ratio <= 1 + 1e-6, (label, asc_ratio)
    return gcert, lam_min, cdelta, D, vals, max_ratio, asc_ratio


# --------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------

SW_NOMINAL = (0.01, 0.03)
SW_TIGHT = (0.003, 0.01)
SETA = (0.02, 0.02)
# (name, x0, r(j) for y_j, umax, expect_active); also make_minimax_exact_golden.py's
BASE_CASES = [
    ("inactive_x0_0_r_1_0", (0.0, 0.0), lambda j: (1.0, 0.0), 30.0, False),
    ("inactive_x0_08_01_r_1_m03", (0.8, 0.1), lambda j: (1.0, -0.3), 30.0, False),
    ("active_x0_0_r_1_0_umax4", (0.0, 0.0), lambda j: (1.0, 0.0), 4.0, True),
    ("active_x0_1_0_r_1_08_umax3", (1.0, 0.0), lambda j: (1.0, 0.8), 3.0, True),
    ("inactive_timevarying_sin", (0.0, 0.0),
     lambda j: (1.0, 0.4 * math.sin(0.3 * j)), 30.0, False),
]


def cases():
    out = []
    for N in (5, 10):
        for name, x0, rf, umax, act in BASE_CASES:
            refs = [rf(j) for j in range(1, N + 1)]
            out.append((f"{name}_N{N}", N, x0, refs, umax, SW_NOMINAL, act))
    # tighter process-noise bound
    for N in (5, 10):
        out.append((f"tightw_active_x0_0_r_1_0_umax4_N{N}", N, (0.0, 0.0),
                    [(1.0, 0.0)] * N, 4.0, SW_TIGHT, True))
    out.append(("tightw_inactive_x0_0_r_1_0_N10", 10, (0.0, 0.0),
                [(1.0, 0.0)] * 10, 30.0, SW_TIGHT, False))
    return out


def case_head(label, N, umax, x0, refs, sw, Pw, Peta):
    """The first entries of a JSON case (minimax-rt and minimax-exact)."""
    return {
        "label": label,
        "N": N,
        "umax": umax,
        "x0": x0.tolist(),
        "r": [list(r) for r in refs],
        "sw": list(sw),
        "seta": list(SETA),
        "Pw": tolist(Pw),
        "Peta": tolist(Peta),
    }


def solve_all(label, e0, Ev, G, Pb, u_aff, t, umax, raw_errors=(AssertionError,)):
    """The recorded solution and its three cross-checks: (CLARABEL on the
    congruence-scaled LMI, SCS (same formulation), CVXOPT (Schur-complement
    reformulation, no s, no SOC), CLARABEL on the unscaled LMI or None)."""
    sol = solve_clarabel_ladder(e0, Ev, G, Pb, u_aff, t, umax, CLARABEL_TOLS,
                                CLARABEL_OPTS, scaled=True)
    assert sol is not None, (label, "CLARABEL not optimal at any tolerance")
    scs = solve_literal(e0, Ev, G, Pb, u_aff, t, umax, cp.SCS, SCS_OPTS, scaled=True)
    cvo = solve_cvxopt_ladder(e0, Ev, G, Pb, u_aff, t, umax)
    raw = solve_clarabel_ladder(e0, Ev, G, Pb, u_aff, t, umax, CLARABEL_RAW_TOLS,
                                CLARABEL_RAW_OPTS, scaled=False, errors=raw_errors)
    return sol, scs, cvo, raw


def polished_record(pol, K, x0, e0, Ev, d_worst, f_worst, blk=None):
    """The JSON "polished" entry for a Newton polish result pol (u0 from the
    state the controller knows, x0); with blk also the block values
    d_b' P_b d_b of d_worst."""
    Vp = pol["v"].reshape(-1, 2)
    rec = {
        "gamma": pol["gamma"],
        "v": tolist(Vp),
        "u0": (-K @ x0 + Vp[0]).tolist(),
        "tau": pol["tau"].tolist(),
        "nominal_cost": float(np.sum((e0 + Ev @ pol["v"]) ** 2)),
        "kkt_residual": pol["kkt_res"],
        "multipliers_active": pol["lam"].tolist(),
        "newton_iters": pol["iters"],
        "d_worst": d_worst.tolist(),
    }
    if blk is not None:
        rec["d_worst_block_values"] = blk.tolist()
    rec["d_worst_cost"] = f_worst
    return rec


def run_case(A, B, K, label, N, x0, refs, umax, sw, expect_active, rng):
    x0 = np.array(x0, float)
    refs = [tuple(float(c) for c in r) for r in refs]
    Pw = np.diag([1.0 / sw[0] ** 2, 1.0 / sw[1] ** 2])
    Peta = np.diag([1.0 / SETA[0] ** 2, 1.0 / SETA[1] ** 2])
    Pb = block_P(N, Pw, Peta)
    e0, Ev, G, u_aff = build_affine(A, B, K, N, x0, refs)
    assert G.shape == (4 * N, 4 * N) and Ev.shape == (4 * N, 2 * N)

    # affine maps vs direct simulation (random v, d; deterministic rng)
    for _ in range(5):
        vv = rng.standard_normal(2 * N)
        dd = 0.05 * rng.standard_normal(4 * N)
        E1 = simulate_E(A, B, K, N, x0, refs, vv, dd)
        E2 = e0 + Ev @ vv + G @ dd
        assert np.allclose(E1, E2, rtol=1e-12, atol=1e-12), label

    t = tightening(u_aff, Pb)
    assert np.all(t[0] == 0.0), label           # u_0 does not see d
    assert np.all(t < umax), (label, "tightening >= umax", t.max(), umax)

    # recorded: CLARABEL, literal formulation (congruence-scaled, same problem);
    # cross-checks SCS (high accuracy), CVXOPT (Schur complement), CLARABEL on
    # the literal, unscaled LMI (P_b entries ~1e4)
    sol, scs, cvo, raw = solve_all(label, e0, Ev, G, Pb, u_aff, t, umax)
    assert raw is not None, (label, "unscaled CLARABEL not optimal")

    gam, v = sol["gamma"], sol["v"]
    vscale = max(1.0, float(np.max(np.abs(v))))
    checks = {}
    for name, other in (("SCS", scs), ("CVXOPT", cvo), ("CLARABEL_raw", raw)):
        rel = abs(other["gamma"] - gam) / abs(gam)
        dv = float(np.max(np.abs(other["v"] - v)))
        assert rel <= GAMMA_RTOL, (label, name, gam, other["gamma"], rel)
        assert dv <= V_ATOL * vscale, (label, name, dv)
        checks[name] = (other["gamma"], rel, dv, other)

    # active robust input bounds (from the recorded CLARABEL solution)
    unom = np.array([uc + uV @ v for (uc, uV, _) in u_aff])   # (N, 2)
    slack = (umax - t) - np.abs(unom)
    assert np.all(slack >= -1e-6), (label, slack.min())
    active = slack <= ACTIVE_TOL

    # cross-check 4: Newton polish of the smooth reformulation + exact KKT.
    # Only possible when M(tau*) > 0 (not in the S-procedure 'hard case',
    # where the optimum sits on the boundary of the PD cone and f is not smooth).
    e = e0 + Ev @ v
    _, lam_min_sc, _ = certified_gamma(e, G, Pb, np.maximum(sol["tau"], 0.0))
    pol = None
    if lam_min_sc > 1e-6 * max(1.0, np.max(sol["tau"])) and np.all(sol["tau"] > 1e-6):
        # primal active-set loop on top of Newton (start: CLARABEL's flags
        # with a looser tolerance; an IPM leaves active slacks ~1e-6)
        pol, act_p = polish_active_set(e0, Ev, G, Pb, u_aff, t, umax, v, sol["tau"],
                                       slack <= ACTIVE_TOL_LOOSE, label)
        _, _, ep = check_polished(label, pol, act_p, slack, gam, v, vscale, e0, Ev, G, Pb,
                                  u_aff, t, umax)
        active = act_p
        # explicit worst case: d* = M^{-1} G'e.  At the optimum d/dtau_b = 0
        # gives d*_b'P_b d*_b = 1 for every block, hence ||e+G d*||^2 = gamma:
        # the S-procedure is lossless and gamma is the exact minimax value.
        Mp = scipy.linalg.block_diag(*[tb * P for tb, P in zip(pol["tau"], Pb)]) - G.T @ G
        d_worst = np.linalg.solve(Mp, G.T @ ep)
        _, f_worst, _ = check_worst_case(label, d_worst, ep, G, Pb, pol, scs["v"], vscale)
    else:
        # hard case: flags straight from CLARABEL; they must not be borderline
        assert np.array_equal(active, slack <= ACTIVE_TOL_LOOSE), (label, slack)
    for name, other in (("SCS", scs), ("CVXOPT", cvo), ("CLARABEL_raw", raw)):
        dvp = None if pol is None else float(np.max(np.abs(other["v"] - pol["v"])))
        checks[name] = checks[name] + (dvp,)

    e = e0 + Ev @ v
    nominal_cost = float(e @ e)
    # nominal cost by simulation with d = 0
    Es = simulate_E(A, B, K, N, x0, refs, v, np.zeros(4 * N))
    assert abs(float(Es @ Es) - nominal_cost) <= 1e-10 * max(1.0, nominal_cost)
    assert sol["s"] >= nominal_cost * (1 - 1e-7) - 1e-9, (label, sol["s"], nominal_cost)
    assert abs(sol["s"] - nominal_cost) <= 1e-6 * max(1.0, nominal_cost), label
    assert np.all(sol["tau"] >= -1e-9), label

    # certificate: exact gamma for (v*, tau*) must match the solver's gamma;
    # random admissible disturbances and local ascent
    gcert, lam_min, cdelta, _, _, max_ratio, asc_ratio = certificate_checks(
        label, rng, e, G, Pb, sol["tau"], gam)
    assert max(max_ratio, asc_ratio) >= nominal_cost / gam - 1e-12

    # input bounds
    if expect_active:
        assert active.any(), (label, "expected an active robust input bound")
    else:
        assert not active.any(), (label, "unexpected active bound")
    # active flags must not be borderline
    inactive_margin = float(slack[~active].min()) if (~active).any() else None
    assert inactive_margin is None or inactive_margin > 1e-4, (label, inactive_margin)

    V = v.reshape(N, 2)
    u0 = -K @ x0 + V[0]
    assert np.allclose(u0, unom[0], rtol=0, atol=1e-12)

    scs_g, scs_rel, scs_dv, _, scs_dvp = checks["SCS"]
    cvo_g, cvo_rel, cvo_dv, _, cvo_dvp = checks["CVXOPT"]
    raw_g, raw_rel, raw_dv, _, raw_dvp = checks["CLARABEL_raw"]
    polished = None if pol is None else polished_record(pol, K, x0, e0, Ev, d_worst, f_worst)
    case = {
        **case_head(label, N, umax, x0, refs, sw, Pw, Peta),
        "A": tolist(A), "B": tolist(B), "K": tolist(K),
        "G": tolist(G),
        "e0": e0.tolist(),
        "Ev": tolist(Ev),
        "t": tolist(t),
        "gamma": gam,
        "v": tolist(V),
        "u0": u0.tolist(),
        "unom": tolist(unom),
        "tau": sol["tau"].tolist(),
        "s": sol["s"],
        "nominal_cost": nominal_cost,
        "active": active.tolist(),
        "any_active": bool(active.any()),
        "status": "optimal",
        "solver": "CLARABEL",
        "polished": polished,
        "crosscheck": {
            "solver": "SCS",
            "gamma": scs_g,
            "gamma_rel_diff": scs_rel,
            "max_abs_dv": scs_dv,
            "max_abs_dv_vs_polished": scs_dvp,
            "cvxopt_schur_gamma": cvo_g,
            "cvxopt_schur_gamma_rel_diff": cvo_rel,
            "cvxopt_schur_max_abs_dv": cvo_dv,
            "cvxopt_schur_tol": cvo["tol"],
            "clarabel_unscaled_gamma": raw_g,
            "clarabel_unscaled_gamma_rel_diff": raw_rel,
            "clarabel_unscaled_max_abs_dv": raw_dv,
            "clarabel_unscaled_tol": raw["tol"],
            "clarabel_tol": sol["tol"],
            "clarabel_max_abs_dv_vs_polished":
                None if pol is None else float(np.max(np.abs(pol["v"] - v))),
            "clarabel_gamma_rel_diff_vs_polished":
                None if pol is None else abs(pol["gamma"] - gam) / gam,
            "cvxopt_max_abs_dv_vs_polished": cvo_dvp,
            "clarabel_unscaled_max_abs_dv_vs_polished": raw_dvp,
            "gamma_certified": gcert,
            "lambda_min_M_scaled": lam_min,
            "certificate_tau_delta": cdelta,
            "hard_case": bool(cdelta > 0),
            "n_samples": N_SAMPLES,
            "sample_max_ratio": max_ratio,
            "ascent_max_ratio": asc_ratio,
            "min_inactive_slack": inactive_margin,
        },
    }
    timing = {k: (d["wall"], d["solve_time"], d["iters"])
              for k, d in (("CLARABEL", sol), ("SCS", scs), ("CVXOPT_schur", cvo),
                           ("CLARABEL_unscaled", raw))}
    return case, timing


def generator_info(script="tools/reference/make_minimax_golden.py"):
    return common.generator_info(script, "cvxpy", "clarabel", "scs", "cvxopt")


DESCRIPTION = (
    "Robust minimax MPC step ('minimax-rt') as an S-procedure SDP. "
    "Model: wheelchair M=50 Iw=0.05 Iv=2 r=0.2 l=0.10 c=0.05, ZOH dt=0.1 -> A,B; "
    "Q=diag(125,15), R=diag(0.55,0.15); K = LQR gain (solve_discrete_are, "
    "K=(R+B'PB)^-1 B'PA). y_0=x_0, y_j=x_j+eta_j (j>=1), u_j=-K y_j+v_j, "
    "x_{j+1}=A x_j+B u_j+w_j. d=(w_0..w_{N-1},eta_1..eta_N) (4N), blocks "
    "w_j'Pw w_j<=1, eta_j'Peta eta_j<=1, Pw=diag(1/sw^2), Peta=diag(1/seta^2). "
    "E=[Q^.5(y_j-r_j)]_{j=1..N} ++ [R^.5 u_j]_{j=0..N-1} = e0 + Ev v + G d, "
    "v stacked [v_0;v_1;...], r[j] is the reference for y_{j+1}. "
    "min gamma s.t. [[blkdiag(tau_i P_i)-G'G, -G'e(v)],[-e(v)'G, gamma-sum(tau)-s]] PSD, "
    "s>=||e(v)||^2, tau>=0, |unom_j[i]|<=umax-t[j][i], "
    "t[j][i]=sum_b ||P_b^{-1/2} h_{ji,b}||. "
    "tau order = d block order (N w blocks then N eta blocks). "
    "u0=-K x0+v[0]; unom[j]=u_j at d=0. nominal_cost=||e(v*)||^2. "
    "Top-level gamma/v/u0/unom/tau/s/nominal_cost: CLARABEL (tol 1e-9, LMI "
    "congruence-scaled by blkdiag(P_b^-1/2,1), an exactly equivalent problem); "
    "its v is accurate to ~1e-3 only (gamma is flat in v). 'polished': Newton/KKT "
    "refinement of the same optimum (v to ~1e-8, gamma to ~1e-12), with the "
    "exact worst-case d_worst (||e(v*)+G d_worst||^2 = gamma); null in the "
    "S-procedure hard case (M(tau*) singular). active[j][i]: robust input bound "
    "active at the exact optimum = |unom| >= umax-t-1e-6 on the polished "
    "solution = (CLARABEL slack <= 1e-5). crosscheck: SCS (eps 1e-10, same "
    "formulation), CVXOPT (Schur-complement reformulation), CLARABEL on the "
    "unscaled LMI. Matrices row-major nested lists.")


# --------------------------------------------------------------------------
# Command line and output (also used by the xest and exact scripts)
# --------------------------------------------------------------------------

def selected(case_list, only):
    """The cases whose label (first field) contains the --only substring (all if None)."""
    return [c for c in case_list if not only or only in c[0]]


def parse_args(doc, only=False):
    """`--out DIR` (default tests/golden), with only=True also `--only SUBSTR`;
    creates DIR and checks that the three solvers are installed."""
    ap = common.out_dir_parser(doc)
    if only:
        ap.add_argument("--only", default=None, help="substring filter on case labels (debug)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    for s in ("CLARABEL", "SCS", "CVXOPT"):
        assert s in cp.installed_solvers(), f"{s} solver is required"
    return args


def model():
    """The model of this file: ((a1, a2, b1, b2), A, B, K, P) (ZOH, LQR gain, DARE)."""
    coeffs, Ac, Bc = wheelchair_continuous()
    A, B = zoh(Ac, Bc, DT)
    K, P = lqr_gain(A, B, Q, R)
    return coeffs, A, B, K, P


def model_record(coeffs, A, B, K, P=None, k_key="K"):
    """The JSON "model" entry; P (the DARE solution) only if given."""
    a1, a2, b1, b2 = coeffs
    rec = {"M": M, "Iw": IW, "Iv": IV, "r": R_WHEEL, "l": L_AXLE,
           "c": C_FRICTION, "dt": DT, "a1": a1, "a2": a2, "b1": b1, "b2": b2,
           "A": tolist(A), "B": tolist(B), "Q": tolist(Q), "R": tolist(R),
           k_key: tolist(K)}
    if P is not None:
        rec["P_dare"] = tolist(P)
    return rec


def load_golden_gammas():
    """{label: gamma} of the committed tests/golden/minimax_rt.json ({} if absent)."""
    rt_path = os.path.join(common.GOLDEN_DIR, "minimax_rt.json")
    if not os.path.exists(rt_path):
        return {}
    with open(rt_path) as f:
        return {c["label"]: c["gamma"] for c in json.load(f)["cases"]}


def write_golden(out_dir, name, schema_version, description, generator, model_rec,
                 tolerances, out_cases, max_bytes):
    """Write out_dir/name (schema_version, description, generator, model,
    tolerances, cases) and say so; return its path."""
    obj = {
        "schema_version": schema_version,
        "description": description,
        "generator": generator,
        "model": model_rec,
        "tolerances": tolerances,
        "cases": out_cases,
    }
    path = os.path.join(out_dir, name)
    size = common.write_json(path, obj, max_bytes)
    print(f"wrote {path} ({size} bytes, {len(out_cases)} cases)")
    return path


def setup(doc, seed):
    """The start of the xest and exact scripts' main(): (args with --only,
    model(), the committed minimax-rt gammas, the seeded RNG)."""
    args = parse_args(doc, only=True)
    return args, model(), load_golden_gammas(), np.random.default_rng(seed)


def main():
    args = parse_args(__doc__)
    coeffs, A, B, K, P = model()

    rng = np.random.default_rng(SEED)
    out_cases, timings = [], []
    for (label, N, x0, refs, umax, sw, act) in cases():
        c, tm = run_case(A, B, K, label, N, x0, refs, umax, sw, act, rng)
        out_cases.append(c)
        timings.append((label, tm))

    write_golden(args.out, "minimax_rt.json", SCHEMA_VERSION, DESCRIPTION, generator_info(),
                 model_record(coeffs, A, B, K, P),
                 {"active": ACTIVE_TOL, "gamma_rtol": GAMMA_RTOL,
                  "v_atol": V_ATOL, "cert_rtol": CERT_RTOL},
                 out_cases, MAX_BYTES)
    print(f"K = {K.tolist()}")
    for c, (label, tm) in zip(out_cases, timings):
        cc = c["crosscheck"]
        na = sum(sum(row) for row in c["active"])
        print(f"  {label:<40} N={c['N']:<2} umax={c['umax']:<4} gamma={c['gamma']:.10g} "
              f"nom={c['nominal_cost']:.6g} active={na} tmax={max(map(max, c['t'])):.3f} "
              f"dg_scs={cc['gamma_rel_diff']:.1e} dv_scs={cc['max_abs_dv']:.1e} "
              f"dg_cvx={cc['cvxopt_schur_gamma_rel_diff']:.1e} "
              f"dv_cvx={cc['cvxopt_schur_max_abs_dv']:.1e} "
              f"ratio={cc['sample_max_ratio']:.4f}/{cc['ascent_max_ratio']:.4f} "
              f"u0={c['u0']}")
        print("      times [s] (wall / solver / iters): " + "; ".join(
            f"{k} {w:.3f}/{st if st is None else round(st, 4)}/{it}"
            for k, (w, st, it) in tm.items()))
    print("all cross-checks passed")


if __name__ == "__main__":
    main()
