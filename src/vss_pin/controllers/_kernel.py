"""The VSS controller's arithmetic for one step, compiled with Numba.

This is the hot path of :class:`~vss_pin.controllers.vss.VSSController`: all the
per-joint arithmetic of theory.md B2, B3, D2–D6 and E in one call, on two packed
arrays, so that a step costs one ``pin.difference``, this call and one
``pin.rnea``. :mod:`vss_pin.sliding` and :mod:`vss_pin.gains` are the readable
reference implementations; ``tests/test_controllers.py`` checks this kernel
against them.

Layout (rows of ``P``, the constants, and ``S``, the state and outputs) is
fixed by the index constants below. Numba caches the compiled code next to
this file (``cache=True``), so only the first run on a machine compiles.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# design and smoothing codes
FULL, DECOUPLED, SIMPLIFIED = 0, 1, 2
SIGN, SAT, BALANCE, CONTI = 0, 1, 2, 3

# rows of P (constants)
P_LAM, P_LAM2, P_TWO_LAM, P_BETA, P_BETA_M1, P_LAM_OVER_BETA = 0, 1, 2, 3, 4, 5
P_BASE, P_DELTA, P_GAIN, P_DECAY_UP, P_DECAY_DOWN, P_BETA_OVER_LAM, P_PHI_MIN = 6, 7, 8, 9, 10, 11, 12
P_DAMPING = 13
N_P = 14

# rows of S (state, inputs and outputs)
S_E, S_EDOT, S_AD, S_Z, S_EPREV, S_PHI = 0, 1, 2, 3, 4, 5
S_S, S_UHAT, S_KD, S_SIGMA, S_K, S_KBAR, S_U, S_PHI_OUT = 6, 7, 8, 9, 10, 11, 12, 13
S_FV, S_UFV = 14, 15
N_S = 16


def warm_up() -> None:
    """Compile (or load from the cache) the kernel now, so that no step pays for it.

    Numba specialises on read-only arrays: :class:`~vss_pin.trajectory.Reference`
    arrays are read-only, so both variants of v_d and a_d are prepared.
    """
    n = 2
    P = np.ones((N_P, n))
    S = np.ones((N_S, n))
    z = np.zeros(n)
    frozen = np.zeros(n)
    frozen.setflags(write=False)
    m = np.zeros((n, n))
    for ref in (frozen, z):
        for linear in (True, False):
            step(FULL, BALANCE, True, linear, z, ref, z, ref, ref, P, S, m, m.copy(), m.copy(), 1e-3)


@njit(cache=True, error_model="numpy")
def step(
    design: int,
    law: int,
    first: bool,
    linear: bool,
    e_in: np.ndarray,
    q_ref: np.ndarray,
    v: np.ndarray,
    v_ref: np.ndarray,
    a_ref: np.ndarray,
    P: np.ndarray,
    S: np.ndarray,
    bD: np.ndarray,
    C: np.ndarray,
    W: np.ndarray,
    dt: float,
) -> float:
    """One step of the VSS arithmetic, in place on ``S``; returns max_i β_i k̄_i T / Φ_i.

    Inputs: e = q ⊖ q_d (``e_in``; or, when ``linear`` — every joint a vector
    space, nq = nv — ``e_in`` is q and e = q − q_d is formed here), v, v_d and
    a_d; they are copied into rows
    S_E, S_EDOT (ė = v − v_d) and S_AD. Also read from ``S``: the integral z and the
    previous error (S_Z, S_EPREV; z is advanced here by the trapezoidal rule,
    except on the ``first`` step, where z(0) was set so that s(0) = 0)
    and Φ (S_PHI, advanced here by D6 when ``law`` is BALANCE). Outputs: s, û,
    k^d, σ, k, k̄, the command u (G_i(û_i − k̄_iσ_i), or m̂_i(…) for SIMPLIFIED)
    the Φ used in this step (S_PHI_OUT), F̂_v v (S_FV, with the damping in row
    P_DAMPING) and u + F̂_v v (S_UFV): the torque terms besides Pinocchio's.
    ``P[P_BASE]`` holds β(F + η), or β(d + η) for SIMPLIFIED. ``C`` receives the
    coupling matrix (FULL) and ``W`` the LU factors of I − C.
    """
    n = S.shape[1]
    e = S[S_E]
    e_dot = S[S_EDOT]
    a_d = S[S_AD]
    z = S[S_Z]
    e_prev = S[S_EPREV]
    phi = S[S_PHI]
    s = S[S_S]
    u_hat = S[S_UHAT]
    k_d = S[S_KD]
    sigma = S[S_SIGMA]
    k = S[S_K]
    k_bar = S[S_KBAR]
    u = S[S_U]
    half = 0.5 * dt
    for i in range(n):
        e[i] = e_in[i] - q_ref[i] if linear else e_in[i]
        e_dot[i] = v[i] - v_ref[i]
        a_d[i] = a_ref[i]
        S[S_FV, i] = P[P_DAMPING, i] * v[i]
        if not first:
            z[i] += half * (e[i] + e_prev[i])  # B2, trapezoidal ∫e dt
        e_prev[i] = e[i]
        lam2 = P[P_LAM2, i]
        two_lam = P[P_TWO_LAM, i]
        s[i] = e_dot[i] + two_lam * e[i] + lam2 * z[i]  # B2
        u_hat[i] = a_d[i] - two_lam * e_dot[i] - lam2 * e[i]  # B3
        k_d[i] = P[P_BETA_M1, i] * abs(a_d[i]) + P[P_BASE, i]  # D3 (coupling added below)
        if law == SIGN:  # E1
            sigma[i] = 1.0 if s[i] > 0.0 else (-1.0 if s[i] < 0.0 else 0.0)
        elif law == CONTI:  # E4
            sigma[i] = s[i] / (abs(s[i]) + P[P_DELTA, i])
        else:  # E2, E3
            x = s[i] / phi[i]
            sigma[i] = 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
        k[i] = P[P_BETA_M1, i] * abs(u_hat[i]) + P[P_BASE, i]  # F2, F3, and D2's k'
    if design == FULL:
        for i in range(n):  # D3's Σ_{j≠i} β_i D_ij |a_d,j|
            acc = 0.0
            for j in range(n):
                acc += bD[i, j] * abs(a_d[j])
            k_d[i] += acc
        for i in range(n):  # k'_i += β_i Σ_j D_ij |û_j − c_j σ_j|
            acc = 0.0
            for j in range(n):
                w = u_hat[j]
                if law == BALANCE:
                    w -= (P[P_LAM_OVER_BETA, j] * phi[j] - k_d[j]) * sigma[j]
                acc += bD[i, j] * abs(w)
            k[i] += acc
        for i in range(n):  # C_ij = β_i D_ij |σ_j| and W = I − C
            for j in range(n):
                C[i, j] = bD[i, j] * abs(sigma[j])
                W[i, j] = (1.0 if i == j else 0.0) - C[i, j]
        # (I − C) k = k': LU without pivoting is stable for a non-singular M-matrix
        for p in range(n):
            piv = W[p, p]
            for r in range(p + 1, n):
                f = W[r, p] / piv
                if f != 0.0:
                    for c in range(p + 1, n):
                        W[r, c] -= f * W[p, c]
                    k[r] -= f * k[p]
        for r in range(n - 1, -1, -1):
            acc = k[r]
            for c in range(r + 1, n):
                acc -= W[r, c] * k[c]
            k[r] = acc / W[r, r]
    worst = 0.0
    for i in range(n):
        if law == BALANCE:  # D5
            kb = k[i] - k_d[i] + P[P_LAM_OVER_BETA, i] * phi[i]
            k_bar[i] = kb if kb > 0.0 else 0.0
            ratio = P[P_BETA, i] * k_bar[i] * dt / phi[i]
            if ratio > worst:
                worst = ratio
        else:
            k_bar[i] = k[i]
        u[i] = P[P_GAIN, i] * (u_hat[i] - k_bar[i] * sigma[i])  # B4 / F3
        S[S_UFV, i] = u[i] + S[S_FV, i]
        S[S_PHI_OUT, i] = phi[i]
        if law == BALANCE:  # D6, exact update with k^d held, then the floor
            star = P[P_BETA_OVER_LAM, i] * k_d[i]
            decay = P[P_DECAY_UP, i] if phi[i] <= star else P[P_DECAY_DOWN, i]
            nxt = star + (phi[i] - star) * decay
            phi[i] = nxt if nxt > P[P_PHI_MIN, i] else P[P_PHI_MIN, i]
    return worst
