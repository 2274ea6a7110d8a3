#!/usr/bin/env python3
"""Golden vectors for the two-axis flexible robot arm, H-inf norms and balanced truncation.

Outputs (relative to the repository root):
  tests/golden/arm_design.json -- robot model (seed paper "Robustified control of a
      multivariable robot"): sympy derivation (Christoffel symbols) and jacobian
      linearisation, ZOH discretisation (scipy.signal.cont2discrete), continuous LQR
      with integral action and continuous Kalman filters (scipy.linalg.solve_continuous_are),
      discrete Kalman predictor for the delta-u model (scipy.linalg.solve_discrete_are),
      unconstrained MPC gains (own condensed least-squares implementation, numpy).
  tests/golden/arm_hinf.json   -- H-inf norms of 8 random stable discrete systems:
      python-control 0.10.2 linfnorm (= slycot ab13dd), checked on a dense grid.
  tests/golden/arm_balred.json -- discrete balanced truncation with slycot 0.7.1 ab09ad,
      checked against an own square-root implementation (scipy gramians).

Nothing is read from the Rust code.  Deterministic (fixed numpy seeds) and
self-checking: it stops with an AssertionError if a check fails.

Usage:  python3 tools/reference/make_arm_golden.py [--out DIR]
"""

import argparse
import json
import os

import numpy as np
import scipy
import scipy.linalg as sla
import scipy.signal
import sympy as sp
import control
import slycot

SCHEMA_VERSION = 1
TS = 0.005


def L(a):
    return np.asarray(a, dtype=float).tolist()


def eig_sorted(a):
    e = np.linalg.eigvals(a)
    e = e[np.lexsort((np.round(e.imag, 12), np.round(e.real, 12)))]
    return e


def eig_ri(a, prefix):
    e = eig_sorted(a)
    return {prefix + "_real": L(e.real), prefix + "_imag": L(e.imag)}


def eig_mod(a):
    return L(np.sort(np.abs(np.linalg.eigvals(a)))[::-1])


# --------------------------------------------------------------------------
# 1) Robot arm: model, linearisation, LQR, Kalman, MPC
# --------------------------------------------------------------------------
PAR = {"jm": [32.0, 32.0], "fv": [160.0, 160.0], "k": [2e5, 1.5e5], "d": [200.0, 150.0],
       "a11_const": 300.0, "a11_sin2_q2": 150.0, "a12_cos_q2": 40.0, "a22": 150.0, "v_amp": 200.0,
       "a_q": "[[a11_const + a11_sin2_q2 sin^2(q2), a12_cos_q2 cos(q2)], [a12_cos_q2 cos(q2), a22]]",
       "potential": "V(q) = v_amp sin(q2) cos(q1), G = grad V",
       "coriolis": "c_i = sum_jk 0.5 (dA_ij/dq_k + dA_ik/dq_j - dA_jk/dq_i) qd_j qd_k"}


def arm_model():
    """Symbolic model (exact rationals) -> x0, u0, a_c, b_c (floats), eig(a_c) (30-digit roots)."""
    R = sp.Rational
    qd, qmd, q, qm, tau = (sp.symbols(f"{v}1 {v}2") for v in ("qd", "qmd", "q", "qm", "tau"))
    x, u = sp.Matrix([*qd, *qmd, *q, *qm]), sp.Matrix(tau)
    P = {k: ([sp.nsimplify(e) for e in v] if isinstance(v, list) else sp.nsimplify(v))
         for k, v in PAR.items() if not isinstance(v, str)}
    Jm, Fv, K, D = (sp.diag(*P[k]) for k in ("jm", "fv", "k", "d"))
    s2, c2 = sp.sin(q[1]), sp.cos(q[1])
    A = sp.Matrix([[P["a11_const"] + P["a11_sin2_q2"] * s2 ** 2, P["a12_cos_q2"] * c2],
                   [P["a12_cos_q2"] * c2, P["a22"]]])
    c = sp.Matrix([sum(R(1, 2) * (sp.diff(A[i, j], q[k]) + sp.diff(A[i, k], q[j])
                                  - sp.diff(A[j, k], q[i])) * qd[j] * qd[k]
                       for j in range(2) for k in range(2)) for i in range(2)])
    V = P["v_amp"] * sp.sin(q[1]) * sp.cos(q[0])
    G = sp.Matrix([sp.diff(V, qi) for qi in q])
    spring = K * (sp.Matrix(qm) - sp.Matrix(q))
    f = sp.Matrix.vstack(A.inv() * (spring - D * sp.Matrix(qd) - c - G),
                         Jm.inv() * (u - Fv * sp.Matrix(qmd) - spring),
                         sp.Matrix(qd), sp.Matrix(qmd))
    G0 = G.subs({q[0]: 0, q[1]: 0})
    qm0 = K.inv() * G0                     # q0 = 0  ->  qm0 = K^-1 G(q0)
    x0 = [0, 0, 0, 0, 0, 0, qm0[0], qm0[1]]
    u0 = list(G0)                          # K (qm0 - q0) = G(q0)
    sub = dict(zip(list(x) + list(u), x0 + u0))
    a_cx = f.jacobian(x).subs(sub)          # exact rational matrix
    a_c = np.array(a_cx.evalf(30), dtype=float)
    b_c = np.array(f.jacobian(u).subs(sub).evalf(30), dtype=float)
    fnum = sp.lambdify((x, u), f, "numpy")
    fx = lambda xx, uu: np.asarray(fnum(xx.reshape(-1, 1), uu.reshape(-1, 1)), dtype=float).ravel()
    x0f, u0f = np.array(x0, dtype=float), np.array(u0, dtype=float)
    res = np.max(np.abs(fx(x0f, u0f)))
    assert res < 1e-9, res
    # finite-difference check of the sympy jacobians (central, relative to column scale)
    for M, z, idx in ((a_c, x0f, 0), (b_c, u0f, 1)):
        for j in range(M.shape[1]):
            h = 1e-6 * max(1.0, abs(z[j]))
            zp, zm = z.copy(), z.copy()
            zp[j] += h
            zm[j] -= h
            col = ((fx(zp, u0f) - fx(zm, u0f)) if idx == 0 else (fx(x0f, zp) - fx(x0f, zm))) / (2 * h)
            assert np.allclose(col, M[:, j], rtol=1e-6, atol=1e-6 * np.max(np.abs(M))), (idx, j)
    # eigenvalues of the exact a_c: roots of its characteristic polynomial (mpmath, 30 digits)
    lam = sp.Symbol("lam")
    cpoly = sp.Poly(a_cx.charpoly(lam).as_expr(), lam)
    nzero = min(k for k, cf in enumerate(reversed(cpoly.all_coeffs())) if cf != 0)
    red = sp.Poly(sp.cancel(cpoly.as_expr() / lam ** nzero), lam)
    ev = np.array([complex(r) for r in red.nroots(n=30, maxsteps=500)] + [0.0] * nzero)
    ev = ev[np.lexsort((ev.imag, ev.real))]
    evn = eig_sorted(a_c)
    assert np.max(np.abs(ev - evn)) < 1e-9 * np.max(np.abs(ev)), (ev, evn)
    print(f"  model: |xdot(x0,u0)| = {res:.1e}, c(q,qd) = {list(sp.simplify(c))},"
          f" {nzero} exact zero eigenvalues")
    return x0f, u0f, a_c, b_c, ev


def care_checked(a, b, q, r):
    p = sla.solve_continuous_are(a, b, q, r)
    res = a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T @ p) + q
    rel = np.linalg.norm(res) / np.linalg.norm(p)
    return p, rel


def kalman_c(a, c, v, w):
    s, rel = care_checked(a.T, c.T, v, w)
    assert rel < 1e-8, rel
    gain = s @ c.T @ np.linalg.inv(w)
    obs = a - gain @ c
    assert np.max(np.linalg.eigvals(obs).real) < 0
    return {"v": L(v), "w": L(w), "sigma": L(s), "gain": L(gain),
            **eig_ri(obs, "eig_obs"), "care_residual_rel": rel}


def mpc_gains(a, b, n1, n2, nu, qj, rj):
    """Condensed unconstrained MPC: first move du(k) = F_r x_sp - L_2 xI(k)."""
    n, m = b.shape
    nx = qj.shape[0]
    cx = np.hstack([np.eye(nx), np.zeros((nx, n - nx))])
    pw = [np.linalg.matrix_power(a, i) for i in range(n2 + 1)]
    rows = n2 - n1 + 1
    psi = np.vstack([cx @ pw[i] for i in range(n1, n2 + 1)])
    theta = np.zeros((rows * nx, nu * m))
    for r_, i in enumerate(range(n1, n2 + 1)):
        for j in range(min(i, nu)):
            theta[r_ * nx:(r_ + 1) * nx, j * m:(j + 1) * m] = cx @ pw[i - 1 - j] @ b
    qbar = np.kron(np.eye(rows), qj)
    rbar = np.kron(np.eye(nu), rj)
    tsp = np.kron(np.ones((rows, 1)), np.eye(nx))
    # recorded: least squares on the square-root form (better conditioned)
    qh, rh = np.sqrt(qbar), np.sqrt(rbar)
    mstack = np.vstack([qh @ theta, rh])
    rhs = np.vstack([qh @ np.hstack([tsp, -psi]), np.zeros((nu * m, nx + n))])
    kfull = np.linalg.lstsq(mstack, rhs, rcond=None)[0]
    f_r, l2 = kfull[:m, :nx], -kfull[:m, nx:]
    # cross-check: normal equations
    h = theta.T @ qbar @ theta + rbar
    kn = np.linalg.solve(h, theta.T @ qbar @ np.hstack([tsp, -psi]))
    dif = np.max(np.abs(kn[:m] - kfull[:m])) / np.max(np.abs(kfull[:m]))
    assert dif < 1e-6, dif
    return f_r, l2, dif, np.linalg.cond(h)


def make_design():
    print("arm_design:")
    x0, u0, a_c, b_c, ev_a_c = arm_model()
    c_y = np.zeros((2, 8))
    c_y[0, 6] = c_y[1, 7] = 1.0
    c_z = np.vstack([c_y, a_c[:2]])
    a_d, b_d, *_ = scipy.signal.cont2discrete((a_c, b_c, c_y, np.zeros((2, 2))), TS, method="zoh")
    big = sla.expm(np.block([[a_c, b_c], [np.zeros((2, 10))]]) * TS)
    assert np.allclose(big[:8, :8], a_d, rtol=1e-12, atol=1e-14)
    assert np.allclose(big[:8, 8:], b_d, rtol=1e-12, atol=1e-14)
    # LQR with integral action on the motor-angle error
    a_i = np.block([[a_c, np.zeros((8, 2))], [c_y, np.zeros((2, 2))]])
    b_i = np.vstack([b_c, np.zeros((2, 2))])
    q_j1 = np.diag([1, 1, 1, 1, 20, 80, 50, 80, 5000, 4000.0])
    r_j1 = np.diag([1e-7, 1e-9])
    p, rel = care_checked(a_i, b_i, q_j1, r_j1)
    assert rel < 1e-8, rel
    lg = np.linalg.solve(r_j1, b_i.T @ p)
    acl = a_i - b_i @ lg
    assert np.max(np.linalg.eigvals(acl).real) < 0
    print(f"  LQR: CARE residual {rel:.1e}, slowest pole {np.max(np.linalg.eigvals(acl).real):.4g}")
    v = 1e5 * b_c @ b_c.T + 1e-8 * np.eye(8)
    ka = kalman_c(a_c, c_z, v, np.diag([1e-6, 1e-6, 0.1, 0.1]))
    kp = kalman_c(a_c, c_y, v, np.diag([1e-6, 1e-6]))
    # discrete Kalman predictor for the delta-u model
    a_dl = np.block([[a_d, b_d], [np.zeros((2, 8)), np.eye(2)]])
    b_dl = np.vstack([b_d, np.eye(2)])
    c_dl = np.hstack([c_z, np.zeros((4, 2))])
    v2 = sla.block_diag(1e5 * b_d @ b_d.T + 1e-8 * np.eye(8), 1e4 * np.eye(2))
    w2 = np.diag([1e-6, 1e-6, 0.1, 0.1])
    sig = sla.solve_discrete_are(a_dl.T, c_dl.T, v2, w2)
    s_inv = np.linalg.inv(c_dl @ sig @ c_dl.T + w2)
    dres = a_dl @ sig @ a_dl.T + v2 - a_dl @ sig @ c_dl.T @ s_inv @ c_dl @ sig @ a_dl.T - sig
    drel = np.linalg.norm(dres) / np.linalg.norm(sig)
    assert drel < 1e-8, drel
    k2 = a_dl @ sig @ c_dl.T @ s_inv
    assert np.max(np.abs(np.linalg.eigvals(a_dl - k2 @ c_dl))) < 1
    print(f"  Kalman: CARE residuals {ka['care_residual_rel']:.1e} / {kp['care_residual_rel']:.1e},"
          f" DARE residual {drel:.1e}")
    # MPC
    n1, n2, nu = 8, 58, 14
    q_j0 = np.diag([1, 1, 1, 1, 80, 30, 30, 30.0])
    r_j0 = np.diag([1e-7, 1e-8])
    f_r, l2, mdif, hcond = mpc_gains(a_dl, b_dl, n1, n2, nu, q_j0, r_j0)
    mods = np.abs(np.linalg.eigvals(a_dl - b_dl @ l2))
    print(f"  MPC: lstsq vs normal equations {mdif:.1e} (cond H {hcond:.1e}),"
          f" max |eig(A_dl - B_dl L_2)| = {mods.max():.6f}"
          + ("" if mods.max() < 1 else "  ** NOT STABLE **"))
    return {
        "schema_version": SCHEMA_VERSION,
        "state": ["qd1", "qd2", "qmd1", "qmd2", "q1", "q2", "qm1", "qm2"], "input": ["tau1", "tau2"],
        "params": PAR, "x0": L(x0), "u0": L(u0),
        "a_c": L(a_c), "b_c": L(b_c),
        "eig_a_c_real": L(ev_a_c.real), "eig_a_c_imag": L(ev_a_c.imag),
        "c_y": L(c_y), "c_z": L(c_z), "ts": TS, "a_d": L(a_d), "b_d": L(b_d),
        "lqr_q": L(q_j1), "lqr_r": L(r_j1), "lqr_p": L(p), "lqr_gain": L(lg),
        **eig_ri(acl, "lqr_eig_cl"), "lqr_care_residual_rel": rel,
        "kalman_a": ka, "kalman_p": kp,
        "dkalman": {"v": L(v2), "w": L(w2), "sigma": L(sig), "gain": L(k2),
                    "eig_obs_abs": eig_mod(a_dl - k2 @ c_dl), "dare_residual_rel": drel},
        "mpc": {"n1": n1, "n2": n2, "nu": nu, "q": L(q_j0), "r": L(r_j0), "l2": L(l2), "f_r": L(f_r),
                "eig_cl_abs": eig_mod(a_dl - b_dl @ l2), "stable": bool(mods.max() < 1)},
    }


# --------------------------------------------------------------------------
# 2) H-infinity norms of discrete systems (python-control linfnorm / ab13dd)
# --------------------------------------------------------------------------
def random_stable(rng, n, m, p, n_light, with_d, scale):
    """Random orthogonal similarity of a block-diagonal real Schur form."""
    blocks, poles = [], []
    n_pairs = n // 2
    for k in range(n_pairs):
        light = k < n_light
        r = rng.uniform(0.97, 0.999) if light else rng.uniform(0.2, 0.9)
        th = rng.uniform(0.05, 3.0)
        g = rng.uniform(0.5, 2.0)
        blocks.append(r * np.array([[np.cos(th), g * np.sin(th)], [-np.sin(th) / g, np.cos(th)]]))
        poles.append((r, th))
    if n % 2:
        r = rng.uniform(-0.9, 0.9)
        blocks.append(np.array([[r]]))
        poles.append((abs(r), 0.0 if r > 0 else np.pi))
    qo, rr = np.linalg.qr(rng.standard_normal((n, n)))
    qo = qo * np.sign(np.diag(rr))
    a = qo @ sla.block_diag(*blocks) @ qo.T
    b, c = rng.standard_normal((n, m)), rng.standard_normal((p, n))
    d = rng.standard_normal((p, m)) if with_d else np.zeros((p, m))
    if scale:
        s = np.ones(n)
        idx = rng.choice(n, size=max(1, n // 3), replace=False)
        s[idx] = 10.0 ** rng.uniform(1.0, 3.0, size=idx.size)
        a, b, c = (a * s[None, :]) / s[:, None], b / s[:, None], c * s[None, :]
    return a, b, c, d, poles


def freqresp(a, b, c, d, dt, omegas, chunk=512):
    """G(e^{jwT}) = C (zI - A)^-1 B + D for an array of w (numpy solve)."""
    n = a.shape[0]
    out = []
    for k in range(0, len(omegas), chunk):
        z = np.exp(1j * np.asarray(omegas[k:k + chunk]) * dt)
        mats = z[:, None, None] * np.eye(n)[None] - a[None]
        out.append(c[None] @ np.linalg.solve(mats, np.broadcast_to(b, (len(z),) + b.shape)) + d[None])
    return np.concatenate(out)


def sigma_max(a, b, c, d, dt, omegas):
    return np.linalg.svd(freqresp(a, b, c, d, dt, omegas), compute_uv=False)[:, 0]


HINF_CASES = [  # n, m, p, lightly damped pairs, nonzero D, bad scaling
    (2, 1, 1, 1, True, False), (4, 2, 1, 1, False, False), (6, 1, 3, 0, True, True),
    (10, 2, 2, 2, False, True), (16, 3, 2, 2, True, True), (24, 4, 3, 1, False, True),
    (30, 2, 4, 3, True, True), (40, 4, 4, 3, True, True)]


def make_hinf():
    print("arm_hinf:")
    rng = np.random.default_rng(20240611)
    wn = np.pi / TS
    cases = []
    for (n, m, p, nl, wd, sc) in HINF_CASES:
        a, b, c, d, poles = random_stable(rng, n, m, p, nl, wd, sc)
        assert np.max(np.abs(np.linalg.eigvals(a))) < 1
        hinf, wpk = control.linfnorm(control.ss(a, b, c, d, TS), tol=1e-10)
        grid = [np.linspace(0.0, wn, 20001)]
        for (r, th) in poles:   # densify around every pole angle (sharp peaks)
            grid.append(np.clip(th + (1 - r) * np.linspace(-8, 8, 801), 0, np.pi) / TS)
        grid = np.concatenate(grid)
        gmax = sigma_max(a, b, c, d, TS, grid).max()
        assert 0.9 * hinf <= gmax <= hinf * (1 + 1e-8), (gmax, hinf)
        at_pk = sigma_max(a, b, c, d, TS, [wpk])[0]
        assert abs(at_pk - hinf) <= 1e-7 * hinf, (at_pk, hinf)
        om = [0.0, 0.21 * wn, 0.5 * wn, float(wpk), wn]
        sv = sigma_max(a, b, c, d, TS, om)
        print(f"  n={n:<2} m={m} p={p} hinf={hinf:.10g} at w={wpk:.6g} rad/s"
              f" (grid max/hinf = {gmax / hinf:.8f})")
        cases.append({"label": f"n{n}_m{m}_p{p}", "n": n, "m": m, "p": p,
                      "lightly_damped_pairs": nl, "badly_scaled": sc,
                      "a": L(a), "b": L(b), "c": L(c), "d": L(d), "dt": TS,
                      "hinf": float(hinf), "peak_omega": float(wpk),
                      "grid_max": float(gmax), "grid_points": int(grid.size),
                      "sigma_max_at": [{"omega": float(w), "sigma_max": float(s)} for w, s in zip(om, sv)]})
    return {"schema_version": SCHEMA_VERSION, "tool": "control.linfnorm(tol=1e-10) -> slycot.ab13dd",
            "cases": cases}


# --------------------------------------------------------------------------
# 3) Discrete balanced truncation (slycot ab09ad)
# --------------------------------------------------------------------------
def own_balred(a, b, c, nr):
    """Square-root balanced truncation from scipy discrete Lyapunov gramians."""
    wc = sla.solve_discrete_lyapunov(a, b @ b.T)
    wo = sla.solve_discrete_lyapunov(a.T, c.T @ c)
    lc, lo = np.linalg.cholesky(wc), np.linalg.cholesky(wo)
    u, s, vt = np.linalg.svd(lo.T @ lc)
    t = lc @ vt[:nr].T / np.sqrt(s[:nr])
    ti = (u[:, :nr] / np.sqrt(s[:nr])).T @ lo.T
    return ti @ a @ t, ti @ b, c @ t, s


def markov(a, b, c, d, k):
    out, x = [d], b
    for _ in range(k - 1):
        out.append(c @ x)
        x = a @ x
    return out


def make_balred():
    print("arm_balred:")
    rng = np.random.default_rng(777)
    nr = 4
    systems = []
    for n in (8, 12, 20):
        a, b, c, d, _ = random_stable(rng, n, 2, 2, 2, True, False)
        systems.append((f"random_n{n}", a, b, c, d))
    n = 20
    a = np.zeros((n, n))
    for i in range(9):
        a[2 * i + 2:2 * i + 4, 2 * i:2 * i + 2] = np.eye(2)
    b = np.vstack([np.eye(2), np.zeros((n - 2, 2))])
    c = np.hstack([0.6 ** i * rng.standard_normal((2, 2)) for i in range(10)])
    systems.append(("fir_youla_n20", a, b, c, rng.standard_normal((2, 2))))
    om = [0.0, 10.0, 100.0, 300.0, 450.0, np.pi / TS]
    cases = []
    for (label, a, b, c, d) in systems:
        n, m, p = a.shape[0], b.shape[1], c.shape[0]
        nr_out, ar, br, cr, hsv = slycot.ab09ad("D", "B", "N", n, m, p, a.copy(), b.copy(), c.copy(),
                                                nr=nr, tol=0.0)
        assert nr_out == nr
        ar_o, br_o, cr_o, s_o = own_balred(a, b, c, nr)
        assert np.allclose(hsv, s_o, rtol=1e-8, atol=1e-10 * hsv[0]), (hsv, s_o)
        g = freqresp(ar, br, cr, d, TS, om)
        g_o = freqresp(ar_o, br_o, cr_o, d, TS, om)
        assert np.max(np.abs(g - g_o)) < 1e-8 * np.max(np.abs(g)), np.max(np.abs(g - g_o))
        mk = markov(ar, br, cr, d, 8)
        mk_o = markov(ar_o, br_o, cr_o, d, 8)
        assert max(np.max(np.abs(x - y)) for x, y in zip(mk, mk_o)) < 1e-8 * np.max(np.abs(c))
        full, red = control.ss(a, b, c, d, TS), control.ss(ar, br, cr, d, TS)
        err, werr = control.linfnorm(full - red, tol=1e-10)
        bound = 2.0 * float(np.sum(hsv[nr:]))
        assert hsv[nr] * (1 - 1e-8) <= err <= bound * (1 + 1e-8), (hsv[nr], err, bound)
        print(f"  {label:<14} hsv[0..{nr + 1}] = {np.array2string(hsv[:nr + 1], precision=4)}"
              f"  ||G-Gr||inf = {err:.6g} <= bound {bound:.6g}")
        cases.append({"label": label, "n": n, "m": m, "p": p, "dt": TS,
                      "a": L(a), "b": L(b), "c": L(c), "d": L(d), "nr": nr, "hsv": L(hsv),
                      "ar": L(ar), "br": L(br), "cr": L(cr),
                      "freq_response": [{"omega": float(w), "re": L(gw.real), "im": L(gw.imag)}
                                        for w, gw in zip(om, g)],
                      "markov": [L(x) for x in mk],
                      "err_hinf": float(err), "err_peak_omega": float(werr), "err_bound": bound})
    return {"schema_version": SCHEMA_VERSION,
            "tool": "slycot.ab09ad('D', 'B', 'N', n, m, p, A, B, C, nr=4, tol=0.0) -> (nr, Ar, Br, Cr, hsv)",
            "cases": cases}


def write_json(path, obj):
    obj = {**obj, "generator": {"script": "tools/reference/make_arm_golden.py", "numpy": np.__version__,
                                "scipy": scipy.__version__, "sympy": sp.__version__,
                                "control": control.__version__, "slycot": slycot.__version__}}
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, allow_nan=False)
        f.write("\n")
    print(f"wrote {path} ({os.path.getsize(path)} bytes)")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.normpath(os.path.join(here, "..", "..", "tests", "golden")))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    write_json(os.path.join(args.out, "arm_design.json"), make_design())
    write_json(os.path.join(args.out, "arm_hinf.json"), make_hinf())
    write_json(os.path.join(args.out, "arm_balred.json"), make_balred())
    print("all cross-checks passed")


if __name__ == "__main__":
    main()
