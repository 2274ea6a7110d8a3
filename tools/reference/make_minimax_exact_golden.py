#!/usr/bin/env python3
"""Generate golden reference vectors for the robust "minimax-exact" MPC step (SDP).

Output (relative to the repository root):
  tests/golden/minimax_exact.json

Same model, weights, disturbance sets and residual vector as
make_minimax_golden.py ("minimax-rt"), but instead of the fixed pre-stabilising
gain u_j = -K y_j + v_j the policy is a causal affine disturbance feedback
(Goulart/Kerrigan/Maciejowski 2006) on the OPEN-LOOP output innovations

  zeta_i = y_i - (A^i x0 + sum_{k<i} A^{i-1-k} B u_k)
         = sum_{k<i} A^{i-1-k} w_k + eta_i           (i = 1..N),
  u_j    = v_j + sum_{i=1..j} M_{j,i} zeta_i          (u_0 = v_0),

so U = v + Mbar Zeta, Zeta = Gzeta d, and every residual is affine in
(v, Mbar):  E = e0 + Ev v + (G0 + H Mbar Gzeta) d  (Ev == H).

  minimize gamma over (v, Mbar, tau >= 0, gamma) s.t.
    [[I_4N, e(v), F], [e(v)', gamma - sum tau, 0], [F', 0, blkdiag(tau_b P_b)]] >> 0,
    F = G0 + H Mbar Gzeta,
    |v_ji| + sum_b t_jib <= umax,  t_jib >= ||P_b^{-1/2} h_jib||_2,
    h_ji = row (j,i) of Mbar Gzeta.

Everything is computed with numpy / scipy / cvxpy only (model helpers and the
minimax-rt SDP are imported from make_minimax_golden.py in this directory);
nothing is read from the Rust code.  Deterministic (fixed RNG seed) and
self-checking: aborts with an AssertionError if a check fails.  The only
non-reproducible fields of the JSON are the wall-clock times under
cases[*].timing.

Usage:  python3 tools/reference/make_minimax_exact_golden.py [--out DIR]
"""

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

ACTIVE_TOL = 1e-5        # active flag on the IPM (tol 1e-9) solution: slack <= 1e-5
INACTIVE_MARGIN = 1e-4   # inactive bounds must have slack > 1e-4 (no borderline flags)
GAMMA_RTOL = 1e-5        # required gamma agreement between solvers
U_ATOL = 2e-3            # required max |du0| and max |dU_worst| between solvers
                         # (x max(1, |.|max)); v[1:], Mbar themselves are NOT unique
CERT_RTOL = 1e-7         # sampled ||e+Fd||^2 <= gamma (1 + CERT_RTOL)
N_SAMPLES = 2000
N_ASCENT = 40
SEED = 20240612
MAX_BYTES = 2_000_000
N10_TIME_BUDGET = 60.0   # s, CLARABEL wall time allowed for an N=10 case

# solver options as for minimax-rt (first tolerance reported 'optimal' is used)
CLARABEL_TOLS = rt.CLARABEL_TOLS
CLARABEL_OPTS = rt.CLARABEL_OPTS
CLARABEL_RAW_TOLS = rt.CLARABEL_RAW_TOLS
CLARABEL_RAW_OPTS = rt.CLARABEL_RAW_OPTS
SCS_OPTS = rt.SCS_OPTS
CVXOPT_TOLS = (1e-9, 1e-8, 1e-7, 1e-6)   # CVXOPT "fails" at tight tols for N=10
CVXOPT_OPTS = rt.CVXOPT_OPTS


# --------------------------------------------------------------------------
# Affine maps (open loop, u = U free):  E = e0 + H U + G0 d,  Zeta = Gzeta d
# --------------------------------------------------------------------------

w_block, eta_block = rt.w_block, rt.eta_block


def build_maps(A, B, N, x0, refs):
    """Exact propagation of (const, U-part, d-part) of x_j in open loop."""
    nu, nd = 2 * N, 4 * N
    xc, xU, xD = np.array(x0, float), np.zeros((2, nu)), np.zeros((2, nd))
    trk_c, trk_U, trk_D, zeta = [], [], [], []
    for j in range(N):
        xc, xU, xD = A @ xc, A @ xU, A @ xD
        xU[:, 2 * j:2 * j + 2] += B
        xD[:, w_block(j)] += np.eye(2)
        # x_{j+1}; y_{j+1} = x_{j+1} + eta_{j+1}; zeta_{j+1} = d-part of y_{j+1}
        yD = xD.copy()
        yD[:, eta_block(N, j + 1)] += np.eye(2)
        zeta.append(yD)
        rj = np.asarray(refs[j], float)
        trk_c.append(Q_HALF @ (xc - rj))
        trk_U.append(Q_HALF @ xU)
        trk_D.append(Q_HALF @ yD)
    Gzeta = np.vstack(zeta)                                     # 2N x 4N
    e0 = np.concatenate(trk_c + [np.zeros(2)] * N)              # 4N
    H = np.vstack(trk_U + [np.kron(np.eye(N), R_HALF)])         # 4N x 2N
    G0 = np.vstack(trk_D + [np.zeros((2 * N, nd))])             # 4N x 4N
    return e0, H.copy(), G0, Gzeta, H


def mbar_mask(N):
    """True where Mbar may be nonzero: block (row u_j, col zeta_i), 1<=i<=j."""
    mask = np.zeros((2 * N, 2 * N), bool)
    for j in range(N):
        for i in range(1, j + 1):
            mask[2 * j:2 * j + 2, 2 * (i - 1):2 * i] = True
    return mask


def simulate_policy(A, B, N, x0, refs, v, Mbar, d):
    """Direct simulation of the implementable policy: zeta_i is computed online
    from the measurement y_i and the inputs actually applied."""
    v = v.reshape(N, 2)
    w = [d[w_block(j)] for j in range(N)]
    eta = {j: d[eta_block(N, j)] for j in range(1, N + 1)}
    x = np.array(x0, float)
    xol = np.array(x0, float)         # A^i x0 + sum_k A^{i-1-k} B u_k (applied u)
    zetas = []                        # zeta_1..zeta_j
    trk, inp = [], []
    for j in range(N):
        u = v[j].copy()
        for i in range(1, j + 1):
            u += Mbar[2 * j:2 * j + 2, 2 * (i - 1):2 * i] @ zetas[i - 1]
        inp.append(R_HALF @ u)
        x = A @ x + B @ u + w[j]
        xol = A @ xol + B @ u
        y = x + eta[j + 1]
        zetas.append(y - xol)
        trk.append(Q_HALF @ (y - np.asarray(refs[j], float)))
    return np.concatenate(trk + inp), np.concatenate(zetas)


def k_policy_embedding(A, B, K, N, x0, v_rt):
    """The minimax-rt policy u_j = -K y_j + v_j (y_0 = x0) written as
    u = v' + Mbar_K Zeta (exact: y_j = A^j x0 + sum A^{j-1-k} B u_k + zeta_j)."""
    n = 2 * N
    L = np.zeros((n, n))          # u_j <- -K sum_{k<j} A^{j-1-k} B u_k
    c = np.zeros(n)
    Kz = np.zeros((n, n))
    V = v_rt.reshape(N, 2)
    for j in range(N):
        c[2 * j:2 * j + 2] = -K @ np.linalg.matrix_power(A, j) @ x0 + V[j]
        for k in range(j):
            L[2 * j:2 * j + 2, 2 * k:2 * k + 2] = -K @ np.linalg.matrix_power(A, j - 1 - k) @ B
        if j >= 1:
            Kz[2 * j:2 * j + 2, 2 * (j - 1):2 * j] = -K
    IL = np.linalg.inv(np.eye(n) - L)
    return IL @ c, IL @ Kz


# --------------------------------------------------------------------------
# SDP
# --------------------------------------------------------------------------

def robust_rows(N, Gzeta, Pblocks):
    """Structurally nonzero blocks of h_ji (row (j,i) of Mbar Gzeta)."""
    mask = mbar_mask(N)
    pat = (mask.astype(float) @ (np.abs(Gzeta) > 0).astype(float)) > 0   # 2N x 4N
    blocks = []
    for r_ in range(2 * N):
        blocks.append([b for b in range(len(Pblocks)) if pat[r_, 2 * b:2 * b + 2].any()])
    return blocks


def solve_sdp(e0, Ev, G0, H, Gzeta, Pblocks, umax, solver, opts, scaled=True,
              form="literal"):
    """minimax-exact SDP.

    scaled=True: congruence blkdiag(I, 1, S), S = blkdiag(P_b^{-1/2}) of the
    LMI, i.e. F -> F S, blkdiag(tau_b P_b) -> diag(tau_b I2): the identical
    problem (same feasible set in (v, Mbar, tau, gamma)), better conditioned
    (P_b entries up to 1.1e4).  form="permuted": same LMI with the blocks in
    the order (d, corner, residual) (used for the CVXOPT cross-check)."""
    nE, nd, nb, nu = G0.shape[0], G0.shape[1], len(Pblocks), H.shape[1]
    N = nu // 2
    S = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pblocks])
    mask = mbar_mask(N)
    idx = np.flatnonzero(mask.flatten(order="F"))       # column-major vec(Mbar)
    nm = len(idx)
    Pm = np.zeros((4 * N * N, nm))
    Pm[idx, np.arange(nm)] = 1.0
    Gz_eff = Gzeta @ S if scaled else Gzeta
    G0_eff = G0 @ S if scaled else G0
    v = cp.Variable(nu)
    m = cp.Variable(nm)
    tau = cp.Variable(nb, nonneg=True)
    gamma = cp.Variable()
    # vec(H Mbar Gz) = (Gz' kron H) vec(Mbar)
    Fvec = G0_eff.flatten(order="F") + (np.kron(Gz_eff.T, H) @ Pm) @ m
    F = cp.reshape(Fvec, (nE, nd), order="F")
    hvec = (np.kron((Gzeta @ S).T, np.eye(nu)) @ Pm) @ m       # vec(Mbar Gzeta S)
    Hd = cp.reshape(hvec, (nu, nd), order="F")
    e = cp.reshape(e0 + Ev @ v, (nE, 1), order="F")
    if scaled:
        T = cp.diag(cp.vec(cp.vstack([tau, tau]), order="F"))
    else:
        T = 0
        for b, P in enumerate(Pblocks):
            Eb = np.zeros((nd, nd))
            Eb[2 * b:2 * b + 2, 2 * b:2 * b + 2] = P
            T = T + tau[b] * Eb
    corner = cp.reshape(gamma - cp.sum(tau), (1, 1), order="F")
    if form == "literal":
        LMI = cp.bmat([[np.eye(nE), e, F],
                       [e.T, corner, np.zeros((1, nd))],
                       [F.T, np.zeros((nd, 1)), T]])
    else:
        LMI = cp.bmat([[T, np.zeros((nd, 1)), F.T],
                       [np.zeros((1, nd)), corner, e.T],
                       [F, e, np.eye(nE)]])
    cons = [LMI >> 0]
    blocks = robust_rows(N, Gzeta, Pblocks)
    tvars = {}
    for r_ in range(nu):
        if not blocks[r_]:
            cons += [v[r_] <= umax, -v[r_] <= umax]
            continue
        tb = cp.Variable(len(blocks[r_]))
        tvars[r_] = tb
        for k, b in enumerate(blocks[r_]):
            cons.append(cp.SOC(tb[k], Hd[r_, 2 * b:2 * b + 2]))
        cons += [v[r_] + cp.sum(tb) <= umax, -v[r_] + cp.sum(tb) <= umax]
    stats = rt.minimize_gamma(gamma, cons, solver, opts)
    Mbar = np.zeros(4 * N * N)
    Mbar[idx] = m.value
    Mbar = Mbar.reshape((nu, nu), order="F")
    return dict(gamma=float(gamma.value), v=np.asarray(v.value, float), Mbar=Mbar,
                tau=np.asarray(tau.value, float), **stats, lmi_size=LMI.shape[0],
                n_vars=nu + nm + nb + 1 + sum(t.size for t in tvars.values()))


def solve_ladder(args, solver, base_opts, tols, keys, **kw):
    last = None
    for tol in tols:
        opts = dict(base_opts, **{k: tol for k in keys})
        try:
            r = solve_sdp(*args, solver, opts, **kw)
            r["tol"] = tol
            return r
        except (cp.error.SolverError, AssertionError) as ex:
            last = ex
    raise AssertionError((solver, "not optimal at any tolerance", last))


def worst_case(e, F, Pblocks, tau):
    """Worst-case disturbance of the S-procedure certificate:
    d* = (blkdiag(tau_b P_b) - F'F)^{-1} F'e (None if that matrix is not
    safely positive definite, the S-procedure 'hard case').  At the optimum
    every block with tau_b > 0 is on its ellipsoid boundary and
    ||e + F d*||^2 = gamma.  Returns (d*, block values d_b'P_b d_b, cost)."""
    T = scipy.linalg.block_diag(*[t_ * P for t_, P in zip(tau, Pblocks)])
    S = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pblocks])
    Ms = S @ (T - F.T @ F) @ S
    if np.linalg.eigvalsh(0.5 * (Ms + Ms.T)).min() <= 1e-7 * max(1.0, np.max(tau)):
        return None, None, None
    d = np.linalg.solve(T - F.T @ F, F.T @ e)
    blk = np.array([d[2 * b:2 * b + 2] @ P @ d[2 * b:2 * b + 2]
                    for b, P in enumerate(Pblocks)])
    return d, blk, float(np.sum((e + F @ d) ** 2))


def tightening(Mbar, Gzeta, Pblocks):
    """t_ji = sum_b ||P_b^{-1/2} h_ji,b||_2, h = Mbar Gzeta (exact worst case)."""
    Hd = Mbar @ Gzeta
    S = [rt.inv_sqrt_psd(P) for P in Pblocks]
    N = Hd.shape[0] // 2
    t = np.zeros((N, 2))
    for j in range(N):
        for i in range(2):
            h = Hd[2 * j + i]
            t[j, i] = sum(np.linalg.norm(S[b] @ h[2 * b:2 * b + 2])
                          for b in range(len(Pblocks)))
    return t


# --------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------

SW = rt.SW_NOMINAL          # (0.01, 0.03)
SETA = rt.SETA              # (0.02, 0.02)
BASE = rt.BASE_CASES        # the 5 base cases of minimax_rt.json
N10_CASES = ("inactive_x0_0_r_1_0", "active_x0_0_r_1_0_umax4")


def cases():
    out = []
    for N in (3, 5):
        for name, x0, rf, umax, act in BASE:
            out.append((f"{name}_N{N}", N, x0, [rf(j) for j in range(1, N + 1)], umax, act))
    for name, x0, rf, umax, act in BASE:
        if name in N10_CASES:
            out.append((f"{name}_N10", 10, x0, [rf(j) for j in range(1, 11)], umax, act))
    return out


tolist = rt.tolist


def run_case(A, B, K, label, N, x0, refs, umax, expect_active, rng, rt_golden):
    x0 = np.array(x0, float)
    refs = [tuple(float(c) for c in r) for r in refs]
    Pw = np.diag([1.0 / SW[0] ** 2, 1.0 / SW[1] ** 2])
    Peta = np.diag([1.0 / SETA[0] ** 2, 1.0 / SETA[1] ** 2])
    Pb = rt.block_P(N, Pw, Peta)
    e0, Ev, G0, Gzeta, H = build_maps(A, B, N, x0, refs)
    nE, nd = 4 * N, 4 * N
    assert G0.shape == (nE, nd) and H.shape == (nE, 2 * N) and Gzeta.shape == (2 * N, nd)
    mask = mbar_mask(N)

    # maps vs direct simulation of the implementable policy (random v, Mbar, d)
    for _ in range(5):
        vv = rng.standard_normal(2 * N)
        MM = np.where(mask, rng.standard_normal((2 * N, 2 * N)), 0.0)
        dd = 0.05 * rng.standard_normal(nd)
        E1, Z1 = simulate_policy(A, B, N, x0, refs, vv, MM, dd)
        E2 = e0 + Ev @ vv + (G0 + H @ MM @ Gzeta) @ dd
        assert np.allclose(E1, E2, rtol=1e-12, atol=1e-12), label
        assert np.allclose(Z1, Gzeta @ dd, rtol=1e-12, atol=1e-14), label

    # the minimax-rt policy (u = -K y + v) is exactly a member of this family:
    # its embedding reproduces rt's affine maps (cross-check of G0, H, Gzeta
    # against make_minimax_golden.build_affine)
    e0_rt, Ev_rt, G_rt, u_aff = rt.build_affine(A, B, K, N, x0, refs)
    vtest = rng.standard_normal(2 * N)
    vK, MK = k_policy_embedding(A, B, K, N, x0, vtest)
    assert np.all(MK[~mask] == 0.0), label
    assert np.allclose(G0 + H @ MK @ Gzeta, G_rt, rtol=0, atol=1e-11), label
    assert np.allclose(e0 + Ev @ vK, e0_rt + Ev_rt @ vtest, rtol=0, atol=1e-11), label

    args = (e0, Ev, G0, H, Gzeta, Pb, umax)
    ckeys = ("tol_gap_abs", "tol_gap_rel", "tol_feas")
    # recorded: CLARABEL on the congruence-scaled literal LMI
    sol = solve_ladder(args, cp.CLARABEL, CLARABEL_OPTS, CLARABEL_TOLS, ckeys)
    if N >= 10:
        assert sol["wall"] <= N10_TIME_BUDGET, (label, "N=10 too slow", sol["wall"])
    assert sol["lmi_size"] == 8 * N + 1
    # cross-checks: SCS (same formulation), CVXOPT (permuted LMI), CLARABEL unscaled
    scs = solve_sdp(*args, cp.SCS, SCS_OPTS)
    cvo = solve_ladder(args, cp.CVXOPT, CVXOPT_OPTS, CVXOPT_TOLS,
                       ("abstol", "reltol", "feastol"), form="permuted")
    raw = solve_ladder(args, cp.CLARABEL, CLARABEL_RAW_OPTS, CLARABEL_RAW_TOLS, ckeys,
                       scaled=False)

    gam, v, Mbar, tau = sol["gamma"], sol["v"], sol["Mbar"], sol["tau"]
    assert np.all(Mbar[~mask] == 0.0), label
    # worst-case disturbance and the input sequence along it (well determined,
    # unlike v[1:] and Mbar, which have large flat directions)
    e = e0 + Ev @ v
    F = G0 + H @ Mbar @ Gzeta
    d_w, blk_w, cost_w = worst_case(e, F, Pb, np.maximum(tau, 0.0))
    U_w = None if d_w is None else v + Mbar @ Gzeta @ d_w
    checks = {}
    for name, other in (("SCS", scs), ("CVXOPT", cvo), ("CLARABEL_unscaled", raw)):
        rel = abs(other["gamma"] - gam) / abs(gam)
        assert rel <= GAMMA_RTOL, (label, name, gam, other["gamma"], rel)
        du0 = float(np.max(np.abs(other["v"][:2] - v[:2])))
        dUw = None
        if d_w is not None:
            eo = e0 + Ev @ other["v"]
            Fo = G0 + H @ other["Mbar"] @ Gzeta
            d_o, _, _ = worst_case(eo, Fo, Pb, np.maximum(other["tau"], 0.0))
            if d_o is not None:
                dUw = float(np.max(np.abs(other["v"] + other["Mbar"] @ Gzeta @ d_o - U_w)))
        checks[name] = dict(
            gamma=other["gamma"], gamma_rel_diff=rel,
            max_abs_du0=du0,
            max_abs_dU_worst=dUw,
            max_abs_dv=float(np.max(np.abs(other["v"] - v))),
            max_abs_dMbar=float(np.max(np.abs(other["Mbar"] - Mbar))),
            max_abs_dtau=float(np.max(np.abs(other["tau"] - tau))),
            tol=other.get("tol"))
        assert du0 <= U_ATOL * max(1.0, float(np.max(np.abs(v[:2])))), (label, name, du0)
        assert dUw is None or dUw <= U_ATOL * max(1.0, float(np.max(np.abs(U_w)))), \
            (label, name, dUw)
    if d_w is not None:
        # blocks with tau_b > 0 on their boundary, cost at d* == gamma
        pos = tau > 1e-6 * max(1.0, np.max(tau))
        assert np.all(np.abs(blk_w[pos] - 1.0) <= 1e-2), (label, blk_w)
        assert np.all(blk_w <= 1.0 + 1e-2), (label, blk_w)
        assert abs(cost_w - gam) <= 1e-4 * gam, (label, cost_w, gam)

    # robust input bounds
    t = tightening(Mbar, Gzeta, Pb)
    assert np.all(t[0] == 0.0), label
    V = v.reshape(N, 2)
    slack = (umax - t) - np.abs(V)
    assert np.all(slack >= -1e-6), (label, slack.min())
    active = slack <= ACTIVE_TOL
    inactive_margin = float(slack[~active].min()) if (~active).any() else None
    assert inactive_margin is None or inactive_margin > INACTIVE_MARGIN, (label, slack)
    if expect_active:
        assert active.any(), (label, "expected an active robust input bound")
    else:
        assert not active.any(), (label, "unexpected active bound")
    # the flags must agree with the SCS solution
    t_s = tightening(scs["Mbar"], Gzeta, Pb)
    slack_s = (umax - t_s) - np.abs(scs["v"].reshape(N, 2))
    assert np.array_equal(slack_s <= ACTIVE_TOL, active), (label, slack, slack_s)

    # certificate for CLARABEL's (v, Mbar, tau)
    nominal_cost = float(e @ e)
    Es, _ = simulate_policy(A, B, N, x0, refs, v, Mbar, np.zeros(nd))
    assert abs(float(Es @ Es) - nominal_cost) <= 1e-10 * max(1.0, nominal_cost)
    assert np.all(tau >= -1e-9), label
    gcert, lam_min, cdelta, D, vals, max_ratio, asc_ratio = rt.certificate_checks(
        label, rng, e, F, Pb, tau, gam, N_SAMPLES, N_ASCENT, CERT_RTOL)
    # realised cost by simulation of the policy for a few of the samples
    for k in range(0, N_SAMPLES, 400):
        Ek, _ = simulate_policy(A, B, N, x0, refs, v, Mbar, D[k])
        assert abs(float(Ek @ Ek) - vals[k]) <= 1e-9 * max(1.0, vals[k]), label

    # comparison with minimax-rt (reported only, not asserted)
    t_rt = rt.tightening(u_aff, Pb)
    rtsol = None
    if np.all(t_rt < umax):
        rtsol = rt.solve_clarabel_ladder(e0_rt, Ev_rt, G_rt, Pb, u_aff, t_rt, umax,
                                         rt.CLARABEL_TOLS, rt.CLARABEL_OPTS, scaled=True)
    g_rt = None if rtsol is None else rtsol["gamma"]
    g_rt_golden = rt_golden.get(label)
    # rt's optimum mapped into this family: exactly the same E(d), so the same
    # certified value (feasible for this SDP, since the input bounds coincide)
    g_rt_embedded = None
    if rtsol is not None:
        vK, MK = k_policy_embedding(A, B, K, N, x0, rtsol["v"])
        eK = e0 + Ev @ vK
        FK = G0 + H @ MK @ Gzeta
        g_rt_embedded, _, _ = rt.certified_gamma(eK, FK, Pb, np.maximum(rtsol["tau"], 0))
    comparison = {
        "gamma_rt": g_rt,
        "gamma_rt_golden": g_rt_golden,
        "gamma_rt_embedded_certified": g_rt_embedded,
        "gamma_exact_over_gamma_rt": None if g_rt is None else gam / g_rt,
        "exact_le_rt": None if g_rt is None else bool(gam <= g_rt * (1 + 1e-7)),
    }

    case = {
        **rt.case_head(label, N, umax, x0, refs, SW, Pw, Peta),
        "A": tolist(A), "B": tolist(B),
        "G0": tolist(G0),
        "H": tolist(H),
        "Gzeta": tolist(Gzeta),
        "e0": e0.tolist(),
        "Ev": tolist(Ev),
        "gamma": gam,
        "v": tolist(V),
        "u0": V[0].tolist(),
        "Mbar": tolist(Mbar),
        "tau": tau.tolist(),
        "t": tolist(t),
        "d_worst": None if d_w is None else d_w.tolist(),
        "U_worst": None if d_w is None else tolist(U_w.reshape(N, 2)),
        "nominal_cost": nominal_cost,
        "active": active.tolist(),
        "any_active": bool(active.any()),
        "min_inactive_slack": inactive_margin,
        "solver": "CLARABEL",
        "status": "optimal",
        "solver_tol": sol["tol"],
        "solver_iters": sol["iters"],
        "lmi_size": sol["lmi_size"],
        "crosscheck": checks,
        "certificate": {
            "gamma_certified": gcert,
            "gamma_certified_rel_diff": abs(gcert - gam) / gam,
            "lambda_min_M_scaled": lam_min,
            "certificate_tau_delta": cdelta,
            "n_samples": N_SAMPLES,
            "sample_max_ratio": max_ratio,
            "ascent_max_ratio": asc_ratio,
            "d_worst_block_values": None if d_w is None else blk_w.tolist(),
            "d_worst_cost": cost_w,
            "hard_case": d_w is None,
        },
        "compare_rt": comparison,
        "timing": {k: {"wall_s": d_["wall"], "solver_s": d_["solve_time"],
                       "iters": d_["iters"]}
                   for k, d_ in (("CLARABEL", sol), ("SCS", scs), ("CVXOPT", cvo),
                                 ("CLARABEL_unscaled", raw))},
    }
    return case


DESCRIPTION = (
    "Robust minimax MPC step ('minimax-exact') with causal affine disturbance "
    "feedback, S-procedure SDP. Model/weights/disturbance sets as minimax_rt.json: "
    "wheelchair M=50 Iw=0.05 Iv=2 r=0.2 l=0.10 c=0.05, ZOH dt=0.1 -> A,B; "
    "Q=diag(125,15), R=diag(0.55,0.15). x_{j+1}=A x_j+B u_j+w_j, y_j=x_j+eta_j "
    "(j=1..N), d=(w_0..w_{N-1},eta_1..eta_N) (4N), w_j'Pw w_j<=1, eta_j'Peta eta_j<=1. "
    "zeta_i=y_i-(A^i x0+sum_{k<i}A^{i-1-k}B u_k)=sum_{k<i}A^{i-1-k}w_k+eta_i "
    "(i=1..N), Zeta=Gzeta d (2N x 4N). Policy u_j=v_j+sum_{i=1..j}M_{j,i}zeta_i, "
    "U=v+Mbar Zeta; Mbar 2N x 2N, rows u_0..u_{N-1}, cols zeta_1..zeta_N, "
    "block (j,i) zero unless 1<=i<=j. E=[Q^.5(y_j-r_j)]_{j=1..N} ++ "
    "[R^.5 u_j]_{j=0..N-1} = e0 + Ev v + (G0 + H Mbar Gzeta) d, Ev == H; "
    "r[j] is the reference for y_{j+1}. "
    "min gamma s.t. [[I,e,F],[e',gamma-sum(tau),0],[F',0,blkdiag(tau_b P_b)]] PSD "
    "(size 8N+1), F=G0+H Mbar Gzeta, tau>=0 (order = d block order), "
    "|v[j][i]|+t[j][i]<=umax, t[j][i]=sum_b ||P_b^{-1/2}(Mbar Gzeta)[2j+i, block b]||. "
    "u0=v[0]. Recorded: CLARABEL (tol 1e-9, LMI congruence-scaled by "
    "blkdiag(I,1,P_b^-1/2), an exactly equivalent problem). active[j][i]: "
    "umax-t-|v| <= 1e-5 (inactive slacks > 1e-4). crosscheck: SCS (eps 1e-10), "
    "CVXOPT (permuted LMI), CLARABEL on the unscaled LMI; v and Mbar are not "
    "unique/ill-determined (gamma is flat), compare gamma. certificate: exact "
    "gamma for the recorded (v,Mbar,tau), 2000 sampled admissible d, local "
    "ascent. compare_rt: gamma of the minimax-rt SDP (u=-K y+v) for the same "
    "case; that policy is exactly a member of this family (embedding checked), "
    "so gamma <= gamma_rt. timing: wall-clock (the only non-reproducible "
    "fields). Matrices row-major nested lists.")


def main():
    args, (coeffs, A, B, K, _), rt_golden, rng = rt.setup(__doc__, SEED)
    out_cases = []
    for (label, N, x0, refs, umax, act) in rt.selected(cases(), args.only):
        t0 = time.perf_counter()
        c = run_case(A, B, K, label, N, x0, refs, umax, act, rng, rt_golden)
        out_cases.append(c)
        tm = c["timing"]
        cc, ce, cr = c["crosscheck"], c["certificate"], c["compare_rt"]
        dwc = "-" if ce["d_worst_cost"] is None else \
            f"{abs(ce['d_worst_cost'] / c['gamma'] - 1):.1e}"
        print(f"{label:<36} N={N:<2} umax={umax:<4} gamma={c['gamma']:.10g} "
              f"nom={c['nominal_cost']:.6g} active={int(np.sum(c['active']))} "
              f"tmax={max(map(max, c['t'])):.3f} "
              f"dg_scs={cc['SCS']['gamma_rel_diff']:.1e} "
              f"dg_cvx={cc['CVXOPT']['gamma_rel_diff']:.1e} "
              f"dg_raw={cc['CLARABEL_unscaled']['gamma_rel_diff']:.1e} "
              f"du0={max(x['max_abs_du0'] for x in cc.values()):.1e} "
              f"dUw={max((x['max_abs_dU_worst'] or float('nan')) for x in cc.values()):.1e} "
              f"dv_scs={cc['SCS']['max_abs_dv']:.1e} dM_scs={cc['SCS']['max_abs_dMbar']:.1e} "
              f"blk_w={'-' if ce['d_worst_block_values'] is None else max(abs(b_ - 1) for b_ in ce['d_worst_block_values']):.1e} "
              f"dw_cost={dwc} "
              f"ratio={ce['sample_max_ratio']:.4f}/{ce['ascent_max_ratio']:.6f} "
              f"rt={cr['gamma_rt']} ratio_rt={cr['gamma_exact_over_gamma_rt']} "
              f"u0={c['u0']}", flush=True)
        print("      times [s] (wall / solver / iters): " + "; ".join(
            f"{k} {d_['wall_s']:.3f}/{d_['solver_s'] if d_['solver_s'] is None else round(d_['solver_s'], 4)}"
            f"/{d_['iters']}" for k, d_ in tm.items())
            + f"; case total {time.perf_counter() - t0:.1f}", flush=True)

    rt.write_golden(args.out, "minimax_exact.json", SCHEMA_VERSION, DESCRIPTION,
                    rt.generator_info("tools/reference/make_minimax_exact_golden.py"),
                    rt.model_record(coeffs, A, B, K, k_key="K_rt"),
                    {"active": ACTIVE_TOL, "inactive_margin": INACTIVE_MARGIN,
                     "gamma_rtol": GAMMA_RTOL, "cert_rtol": CERT_RTOL},
                    out_cases, MAX_BYTES)
    print("all cross-checks passed")


if __name__ == "__main__":
    main()
