"""Thruster clusters, the wrench map and allocation under saturation (MODEL.md section 14).

Thruster i sits at ``p_i`` (D, relative to the geometric centre) and pushes along the unit vector
``t_i`` with a force ``f_i`` between its bounds, ``lo_i <= f_i <= hi_i``. A T-nozzle pushes both
ways (``lo = -hi``); a single nozzle only pushes (``lo = 0``); a failed thruster has
``lo = hi = 0``. The wrench about the CM is ``w = B f`` with column i of B equal to
``[t_i; (p_i - c) x t_i]`` for a CM offset c. Any number of thrusters and any directions work.

Allocators
----------
``pinv``
    ``f = B^+ w``: exact and minimum-norm when nothing saturates; ignores the limits.
``scale``
    ``B^+ w``, lifted along a fixed null-space vector ``n`` (``B n = 0``) until no one-sided
    thruster is asked to pull, then scaled down as a whole until every thruster is within its
    bounds: the wrench keeps its direction and loses magnitude. Without one-sided thrusters
    there is no lift and this is the plain scaled pseudo-inverse.
``redistribute``
    Pseudo-inverse with the null space used to stay clear of the limits (a cascaded generalised
    inverse): thrusters beyond a bound are pinned at it and the rest re-solve the remaining
    wrench, repeatedly. If the free thrusters cannot finish the wrench, fall back to
    ``bounded_lsq``, which finds any exact solution the pinning missed and otherwise the best
    weighted fit.
``bounded_lsq``
    ``min ||W (B f - w)||^2 + eps ||f||^2`` subject to the bounds: the best weighted fit, which may
    change the wrench's direction. W weights torque residuals above force residuals (attitude
    first), so a wrench out of reach gives up force before torque. Solved exactly by a compiled
    primal active-set method (:func:`box_qp_kernel`); when the wrench is within reach it is met
    exactly with the least ``||f||``. ``redistribute`` falls back to it. scipy's ``lsq_linear``
    is the reference in the tests.

If the working thrusters can no longer produce some wrench direction (a failed one-sided nozzle
may do that), ``scale`` ends by clipping to the bounds, while ``redistribute`` and
``bounded_lsq`` give the best weighted fit: the thrusters never exceed their limits.

Astrobee's allocator only clamps each thruster, which distorts the wrench's direction without
bound; its reviewers flagged it. ``tests/test_allocation.py`` shows the difference.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .constants import CM


class RankDeficientGeometry(ValueError):
    """The thruster geometry cannot produce every force and torque."""


def thesis_geometry() -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The DICE three-cluster geometry (thesis section 5.4.2; MODEL.md section 14).

    Horizontal thrusters F1-F3 point along ``z x p_hat`` (tangential, an assumption); vertical
    thrusters F4-F6 point along +z.

    Returns
    -------
    positions_D (6, 3) [m], directions_D (6, 3), names.
    """
    clusters = np.array([[9.5, 0.0, 0.0], [-6.6, 8.4, 0.0], [-6.6, -8.4, 0.0]]) * CM
    z = np.array([0.0, 0.0, 1.0])
    horiz = np.cross(z, clusters / np.linalg.norm(clusters, axis=-1, keepdims=True))
    positions = np.concatenate([clusters, clusters])
    directions = np.concatenate([horiz, np.tile(z, (3, 1))])
    return positions, directions, ["F1", "F2", "F3", "F4", "F5", "F6"]


def wrench_matrix(positions_D, directions_D, cm_offset_D=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The (6, M) map from thruster forces to ``[force; torque about the CM]`` in D.

    Raises
    ------
    RankDeficientGeometry if B has rank < 6.
    """
    p = np.asarray(positions_D, dtype=float) - np.asarray(cm_offset_D, dtype=float)
    t = np.asarray(directions_D, dtype=float)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    b = np.concatenate([t.T, np.cross(p, t).T])
    rank = np.linalg.matrix_rank(b, tol=1e-9 * max(1.0, np.abs(b).max()))
    if rank < 6:
        raise RankDeficientGeometry(
            f"thruster geometry has rank {rank} < 6: it cannot produce every force and torque"
        )
    return b


def bounds(f_max, f_min=None, m: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (M,) from upper limits and optional lower limits (default ``-f_max``)."""
    hi = np.asarray(f_max, dtype=float)
    if m is not None:
        hi = np.broadcast_to(hi, (m,))
    lo = -hi if f_min is None else np.broadcast_to(np.asarray(f_min, dtype=float), hi.shape)
    if np.any(lo > 0) or np.any(hi < 0):
        raise ValueError("thruster bounds must satisfy f_min <= 0 <= f_max")
    return np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)


def lift_vector(b, f_max, f_min=None) -> tuple[np.ndarray, float]:
    """A null-space direction that pushes every working one-sided thruster (``lo = 0 < hi``).

    Solves ``max t`` subject to ``B n = 0``, ``t <= n_i <= 1`` on the one-sided thrusters,
    ``|n_i| <= 1`` on the others and ``n_i = 0`` on failed ones (a linear programme, scipy).

    Returns
    -------
    n (M,) and t. ``t > 0`` means every one-sided thruster can push with no net wrench, so with
    B of rank 6 every wrench can be met with forces inside the bounds once scaled down;
    ``t = 0`` gives ``n = 0``. Without one-sided thrusters n = 0 and t = 1.
    """
    from scipy.optimize import linprog

    b = np.asarray(b, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    one_sided = (lo == 0.0) & (hi > 0.0)
    if not one_sided.any():
        return np.zeros(m), 1.0
    c = np.zeros(m + 1)
    c[-1] = -1.0
    a_ub = np.zeros((int(one_sided.sum()), m + 1))  # t - n_i <= 0
    for row, i in enumerate(np.flatnonzero(one_sided)):
        a_ub[row, i] = -1.0
        a_ub[row, -1] = 1.0
    box = []
    for i in range(m):
        if hi[i] == lo[i]:
            box.append((0.0, 0.0))
        elif one_sided[i]:
            box.append((0.0, 1.0))
        else:
            box.append((-1.0, 1.0))
    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=np.zeros(a_ub.shape[0]),
        A_eq=np.hstack([b, np.zeros((6, 1))]),
        b_eq=np.zeros(6),
        bounds=box + [(0.0, 1.0)],
        method="highs",
    )
    if res.status != 0 or res.x[-1] < 1e-9:
        return np.zeros(m), 0.0
    n = np.where(np.abs(res.x[:m]) < 1e-12, 0.0, res.x[:m])
    return n, float(res.x[-1])


def allocate_pinv(b, wrench):
    """``f = B^+ w`` for wrench (..., 6) -> (..., M)."""
    return np.einsum("ij,...j->...i", np.linalg.pinv(np.asarray(b, dtype=float)), wrench)


def _each(fun, b, wrench, f_max, f_min, extra):
    """``fun(b, pinv, w, lo, hi, extra(b, lo, hi))`` for each wrench (..., 6) -> (..., M).

    Failed thrusters (``lo = hi``) get zero columns, as in the compiled engine.
    """
    b = np.ascontiguousarray(b, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    w = np.asarray(wrench, dtype=float)
    flat = w.reshape(-1, 6)
    out = np.empty((flat.shape[0], m))
    b = np.where((lo == hi)[None, :], 0.0, b)  # failed thrusters take no part
    pinv = np.ascontiguousarray(np.linalg.pinv(b))
    arg = extra(b, lo, hi)
    for k in range(flat.shape[0]):
        out[k] = fun(b, pinv, np.ascontiguousarray(flat[k]), lo, hi, arg)
    return out.reshape(w.shape[:-1] + (m,))


def allocate_scale(b, wrench, f_max, f_min=None):
    """Pseudo-inverse, lifted for one-sided thrusters, scaled into the bounds; keeps direction."""
    return _each(_scale_one, b, wrench, f_max, f_min, lambda b_, lo, hi: lift_vector(b_, hi, lo)[0])


def _scale_one(b, pinv, wrench, lo, hi, lift):
    return scale_kernel(pinv, wrench, lo, hi, lift)[0]


def allocate_redistribute(b, wrench, f_max, f_min=None, weights=None):
    """Pseudo-inverse with redistribution of saturated thrusters; see the module notes."""
    w6 = np.ones(6) if weights is None else np.asarray(weights, dtype=float)
    return _each(redistribute_kernel, b, wrench, f_max, f_min, lambda *_: w6)


def residual_weights(b, torque_priority: float = 10.0) -> np.ndarray:
    """(6,) row weights W: 1 on forces, ``torque_priority / lever`` on torques.

    ``lever`` is the RMS moment arm of the columns (torque per unit force), so that a priority
    of 1 weighs a newton of force like the torque the thrusters make with a newton.
    """
    b = np.asarray(b, dtype=float)
    f = np.linalg.norm(b[:3], axis=0)
    t = np.linalg.norm(b[3:], axis=0)
    used = f > 0
    lever = float(np.sqrt(np.mean(t[used] ** 2))) if used.any() else 1.0
    lever = lever if lever > 0 else 1.0
    return np.array([1.0, 1.0, 1.0] + [torque_priority / lever] * 3)


def allocate_bounded_lsq(b, wrench, f_max, f_min=None, weights=None, regularisation=1e-9):
    """Weighted bounded least squares for wrenches (..., 6) with the compiled kernel."""
    b = np.ascontiguousarray(b, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    w6 = np.ones(6) if weights is None else np.asarray(weights, dtype=float)
    w = np.asarray(wrench, dtype=float)
    flat = w.reshape(-1, 6)
    out = np.empty((flat.shape[0], m))
    for k in range(flat.shape[0]):
        out[k] = box_qp_kernel(b, np.ascontiguousarray(flat[k]), lo, hi, w6, regularisation)
    return out.reshape(w.shape[:-1] + (m,))


def allocate_bounded_lsq_scipy(b, wrench, f_max, f_min=None, weights=None, regularisation=1e-9):
    """The same problem with scipy.optimize.lsq_linear (BVLS): the reference for the kernel."""
    from scipy.optimize import lsq_linear

    b = np.asarray(b, dtype=float)
    w = np.asarray(wrench, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    w6 = np.ones(6) if weights is None else np.asarray(weights, dtype=float)
    bw = b * w6[:, None]
    eps = regularisation * max(float(np.max(np.sum(bw * bw, axis=0))), 1e-300)
    a = np.vstack([bw, np.sqrt(eps) * np.eye(m)])
    flat = w.reshape(-1, 6)
    out = np.empty((flat.shape[0], m))
    for k, wk in enumerate(flat):
        res = lsq_linear(
            a,
            np.concatenate([w6 * wk, np.zeros(m)]),
            bounds=(lo, np.where(hi > lo, hi, lo + 1e-300)),
            method="bvls",
            tol=1e-14,
        )
        out[k] = np.clip(res.x, lo, hi)
    return out.reshape(w.shape[:-1] + (m,))


@nb.njit(cache=True, error_model="numpy")
def _cholesky_solve(a, n, rhs, out):
    """Solve ``a[:n, :n] x = rhs[:n]`` for symmetric positive definite a, into out[:n].

    a's lower triangle is overwritten by the Cholesky factor. Returns False (out untouched) if
    a pivot is not positive beyond 1e-14 of the largest diagonal: the caller then uses LAPACK.
    """
    top = 0.0
    for j in range(n):
        top = max(top, a[j, j])
    if not top > 0.0:
        return False
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 1e-14 * top:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            e = a[i, j]
            for k in range(j):
                e -= a[i, k] * a[j, k]
            a[i, j] = e / d
    for j in range(n):
        e = rhs[j]
        for k in range(j):
            e -= a[j, k] * out[k]
        out[j] = e / a[j, j]
    for j in range(n - 1, -1, -1):
        e = out[j]
        for k in range(j + 1, n):
            e -= a[k, j] * out[k]
        out[j] = e / a[j, j]
    return True


@nb.njit(cache=True, error_model="numpy")
def _householder_qr(x, p, q, diag, vtv):
    """In-place Householder QR of the leading (p, q) block of x, p >= q.

    R's diagonal goes to diag[:q], its upper triangle stays in x; the reflector vectors
    ``v_k`` (``H_k = I - 2 v v^T / (v^T v)``) occupy x[k:, k] with ``v^T v`` in vtv[k]. Returns
    False if a column is, to 1e-12 of the largest, a combination of the previous ones.
    """
    top = 0.0
    for k in range(q):
        norm = 0.0
        for i in range(k, p):
            norm += x[i, k] * x[i, k]
        norm = math.sqrt(norm)
        alpha = -norm if x[k, k] >= 0.0 else norm
        diag[k] = alpha
        x[k, k] -= alpha
        s2 = 0.0
        for i in range(k, p):
            s2 += x[i, k] * x[i, k]
        vtv[k] = s2
        top = max(top, norm)
        if not norm > 1e-12 * top:
            return False
        for j in range(k + 1, q):
            dot = 0.0
            for i in range(k, p):
                dot += x[i, k] * x[i, j]
            fac = 2.0 * dot / s2
            for i in range(k, p):
                x[i, j] -= fac * x[i, k]
    return True


@nb.njit(cache=True, error_model="numpy")
def _reflect(x, k, p, vtv, y):
    """y <- H_k y for the reflector stored by :func:`_householder_qr` in column k."""
    dot = 0.0
    for i in range(k, p):
        dot += x[i, k] * y[i]
    fac = 2.0 * dot / vtv[k]
    for i in range(k, p):
        y[i] -= fac * x[i, k]


@nb.njit(cache=True, error_model="numpy")
def _span_residual(a, cols, nc, r, work):
    """Largest entry of the part of r outside the span of the columns ``a[:, cols[:nc]]``.

    Householder QR with column pivoting (rank-revealing: a column is dependent when what is
    left of it is below 1e-12 of the first pivot), then ``r - Q_k Q_k^T r``.
    """
    y = work[work.shape[0] - 1]
    diag = work[work.shape[0] - 2]
    vtv = work[work.shape[0] - 3]
    for j in range(6):
        for c in range(nc):
            work[j, c] = a[j, cols[c]]
    rank = 0
    first = 0.0
    for k in range(min(6, nc)):
        best = -1.0
        pick = k
        for c in range(k, nc):
            norm = 0.0
            for i in range(k, 6):
                norm += work[i, c] * work[i, c]
            if norm > best:
                best, pick = norm, c
        best = math.sqrt(best)
        if k == 0:
            first = best
        if not best > 1e-12 * first:
            break
        for i in range(6):
            work[i, k], work[i, pick] = work[i, pick], work[i, k]
        alpha = -best if work[k, k] >= 0.0 else best
        diag[k] = alpha
        work[k, k] -= alpha
        s2 = 0.0
        for i in range(k, 6):
            s2 += work[i, k] * work[i, k]
        vtv[k] = s2
        for j in range(k + 1, nc):
            dot = 0.0
            for i in range(k, 6):
                dot += work[i, k] * work[i, j]
            fac = 2.0 * dot / s2
            for i in range(k, 6):
                work[i, j] -= fac * work[i, k]
        rank = k + 1
    for j in range(6):
        y[j] = r[j]
    for k in range(rank):  # Q^T r
        _reflect(work, k, 6, vtv, y)
    for j in range(rank):  # keep the part outside the span
        y[j] = 0.0
    for k in range(rank - 1, -1, -1):  # back to the original coordinates
        _reflect(work, k, 6, vtv, y)
    worst = 0.0
    for j in range(6):
        worst = max(worst, abs(y[j]))
    return worst


@nb.njit(cache=True, error_model="numpy")
def _min_norm_lstsq(a, cols, nc, r, out, work, give_up):
    """``out[:nc] = pinv(a[:, cols[:nc]]) r`` for a (6, M): the least-squares solution of least
    norm over the columns ``cols``; returns the largest entry of its residual ``A out - r``.

    By Householder QR (backward stable, no normal equations): of ``A^T`` when there are six or
    more columns (``x = Q [R^-T r; 0]``), of A when fewer (``x = R^-1 Q^T r``). A column set that
    is rank-deficient to 1e-12 goes to the SVD pseudo-inverse, unless its residual (found by a
    pivoted QR) exceeds ``give_up``: then out is left unset and the residual returned. ``r``
    holds at least six entries (the first six are used); ``work`` is (max(M, 6) + 3,
    max(M, 6)) scratch.
    """
    y = work[work.shape[0] - 1]
    diag = work[work.shape[0] - 2]
    vtv = work[work.shape[0] - 3]
    solved = False
    if nc >= 6:
        for c in range(nc):
            for j in range(6):
                work[c, j] = a[j, cols[c]]
        if _householder_qr(work, nc, 6, diag, vtv):
            for j in range(6):  # R^T z = r, R lower-transposed: forward substitution
                e = r[j]
                for k in range(j):
                    e -= work[k, j] * y[k]
                y[j] = e / diag[j]
            for i in range(6, nc):
                y[i] = 0.0
            for k in range(5, -1, -1):  # x = H_0 ... H_5 [z; 0]
                _reflect(work, k, nc, vtv, y)
            for c in range(nc):
                out[c] = y[c]
            solved = True
    elif nc > 0:
        for j in range(6):
            for c in range(nc):
                work[j, c] = a[j, cols[c]]
        if _householder_qr(work, 6, nc, diag, vtv):
            for j in range(6):
                y[j] = r[j]
            for k in range(nc):  # Q^T r
                _reflect(work, k, 6, vtv, y)
            for j in range(nc - 1, -1, -1):  # R x = (Q^T r)[:nc]
                e = y[j]
                for k in range(j + 1, nc):
                    e -= work[j, k] * out[k]
                out[j] = e / diag[j]
            solved = True
    if not solved and nc > 0:
        worst = _span_residual(a, cols, nc, r, work)
        if worst > give_up:
            return worst
        sub = np.empty((6, nc))
        for j in range(6):
            for c in range(nc):
                sub[j, c] = a[j, cols[c]]
        sol = np.linalg.pinv(sub) @ np.ascontiguousarray(r[:6])
        for c in range(nc):
            out[c] = sol[c]
    worst = 0.0
    for j in range(6):
        acc = -r[j]
        for c in range(nc):
            acc += a[j, cols[c]] * out[c]
        worst = max(worst, abs(acc))
    return worst


@nb.njit(cache=True, error_model="numpy")
def box_qp_kernel(b, wrench, lo, hi, weights, regularisation):
    """``min ||W (B f - w)||^2 + eps ||f||^2`` with ``lo <= f <= hi``: primal active set.

    ``eps = regularisation * max_i ||W b_i||^2``. Starts from f = 0 (always feasible); each pass
    solves the free thrusters exactly with the others on their bounds (a Cholesky solve of the
    positive definite reduced Hessian), steps as far towards that solution as the bounds allow,
    and frees the bound thruster whose multiplier has the wrong sign. The problem is strictly
    convex, so this ends at its unique optimum. A last weighted least-squares step of least norm
    on the free thrusters (:func:`_min_norm_lstsq`) removes the bias eps leaves in the residual.
    """
    return box_qp_from(b, wrench, lo, hi, weights, regularisation, np.zeros(b.shape[1]))


@nb.njit(cache=True, error_model="numpy")
def box_qp_from(b, wrench, lo, hi, weights, regularisation, f0):
    """:func:`box_qp_kernel` started from ``f0`` (M,) clipped into the bounds, its thrusters on
    a bound taken as the first active set: the same optimum, found in fewer passes when f0 is
    near it (the redistribution's last pinned solution, for example)."""
    m = b.shape[1]
    n6 = max(m, 6)
    bw = np.empty((6, m))
    for j in range(6):
        for i in range(m):
            bw[j, i] = weights[j] * b[j, i]
    h = np.empty((m, m))
    for i in range(m):
        for k in range(i + 1):
            acc = 0.0
            for j in range(6):
                acc += bw[j, i] * bw[j, k]
            h[i, k] = acc
            h[k, i] = acc
    top = 0.0
    for i in range(m):
        top = max(top, h[i, i])
    eps = regularisation * max(top, 1e-300)
    for i in range(m):
        h[i, i] += eps
    ww = np.empty(6)
    for j in range(6):
        ww[j] = weights[j] * wrench[j]
    g = np.empty(m)
    for i in range(m):
        acc = 0.0
        for j in range(6):
            acc += bw[j, i] * ww[j]
        g[i] = acc
    f = np.empty(m)
    state = np.zeros(m, dtype=np.int64)  # 0 free, -1 on the lower bound, +1 on the upper
    for i in range(m):
        f[i] = min(max(f0[i], lo[i]), hi[i])
        if hi[i] <= lo[i]:
            state[i] = 2  # failed: fixed for good
            f[i] = lo[i]
        elif f[i] == lo[i]:
            state[i] = -1
        elif f[i] == hi[i]:
            state[i] = 1
    gmax = 0.0
    for i in range(m):
        gmax = max(gmax, abs(g[i]))
    tol = 1e-13 * gmax
    free = np.empty(m, dtype=np.int64)
    hff = np.empty((n6 + 3, n6))
    rhs = np.empty(m)
    target = np.empty(m)
    for _ in range(8 * m + 16):
        nf = 0
        for i in range(m):
            if state[i] == 0:
                free[nf] = i
                nf += 1
        if nf > 0:
            for a in range(nf):
                ia = free[a]
                acc = g[ia]
                for i in range(m):
                    if state[i] != 0:
                        acc -= h[ia, i] * f[i]
                rhs[a] = acc
                for c in range(nf):
                    hff[a, c] = h[ia, free[c]]
            if not _cholesky_solve(hff, nf, rhs, target):
                sol = np.linalg.solve(np.ascontiguousarray(hff[:nf, :nf]), rhs[:nf])
                for a in range(nf):
                    target[a] = sol[a]
            step = 1.0
            block = -1
            side = 0
            for a in range(nf):
                i = free[a]
                d = target[a] - f[i]
                if d > 0.0 and target[a] > hi[i]:
                    t = (hi[i] - f[i]) / d
                    if t < step:
                        step, block, side = t, i, 1
                elif d < 0.0 and target[a] < lo[i]:
                    t = (lo[i] - f[i]) / d
                    if t < step:
                        step, block, side = t, i, -1
            for a in range(nf):
                i = free[a]
                f[i] += step * (target[a] - f[i])
            if block >= 0:
                f[block] = hi[block] if side > 0 else lo[block]
                state[block] = side
                continue
        # optimal on this face: free the bound thruster that most wants to leave its bound
        worst = -1
        most = tol
        for i in range(m):
            grad = -g[i]
            for k in range(m):
                grad += h[i, k] * f[k]
            if state[i] == -1 and -grad > most:
                most, worst = -grad, i
            elif state[i] == 1 and grad > most:
                most, worst = grad, i
        if worst < 0:
            break
        state[worst] = 0
    # polish: remove the regularisation's bias on the free thrusters (weighted, so that at an
    # out-of-reach optimum, where W r is orthogonal to the free columns, nothing moves)
    nf = 0
    for i in range(m):
        if state[i] == 0:
            free[nf] = i
            nf += 1
    if nf > 0:
        wr = np.empty(6)
        for j in range(6):
            acc = wrench[j]
            for i in range(m):
                acc -= b[j, i] * f[i]
            wr[j] = weights[j] * acc
        _min_norm_lstsq(bw, free, nf, wr, target, hff, np.inf)
        inside = True
        for a in range(nf):
            i = free[a]
            if f[i] + target[a] < lo[i] or f[i] + target[a] > hi[i]:
                inside = False
        if inside:
            for a in range(nf):
                f[free[a]] += target[a]
    for i in range(m):
        f[i] = min(max(f[i], lo[i]), hi[i])
    return f


@nb.njit(cache=True, error_model="numpy")
def scale_into(pinv, wrench, lo, hi, lift, out):
    """Compiled :func:`allocate_scale` for one wrench into ``out`` (M,); returns the scale <= 1."""
    m = pinv.shape[0]
    for i in range(m):
        acc = 0.0
        for j in range(6):
            acc += pinv[i, j] * wrench[j]
        out[i] = acc
    # lift along the null-space vector until no one-sided thruster pulls
    alpha = 0.0
    for i in range(m):
        if lo[i] == 0.0 and lift[i] > 0.0 and out[i] < 0.0:
            alpha = max(alpha, -out[i] / lift[i])
    ratio = 1.0
    for i in range(m):
        g = out[i] + alpha * lift[i] if hi[i] > lo[i] else 0.0  # failed thrusters stay off
        out[i] = g
        if g > hi[i]:
            ratio = max(ratio, g / hi[i]) if hi[i] > 0 else np.inf
        elif g < lo[i] and lo[i] < 0:
            ratio = max(ratio, g / lo[i])
    if ratio == np.inf:
        ratio = 1.0
    for i in range(m):
        out[i] = min(max(out[i] / ratio, lo[i]), hi[i])  # the clip is a no-op when feasible
    return 1.0 / ratio


@nb.njit(cache=True, error_model="numpy")
def scale_kernel(pinv, wrench, lo, hi, lift):
    """As :func:`scale_into`, returning (forces, scale)."""
    out = np.empty(pinv.shape[0])
    s = scale_into(pinv, wrench, lo, hi, lift, out)
    return out, s


@nb.njit(cache=True, error_model="numpy")
def redistribute_into(b, pinv, wrench, lo, hi, weights, f, pinned, cols, work):
    """Compiled redistributed pseudo-inverse for one wrench, into f (M,).

    Thrusters beyond a bound are pinned at it and the free ones re-solve what remains by least
    squares of least norm (:func:`_min_norm_lstsq`: Householder QR; the SVD pseudo-inverse only
    for a rank-deficient free set whose span holds the remaining wrench), repeatedly; if they
    cannot finish the wrench, :func:`box_qp_kernel` decides, and the function returns True.
    ``pinned`` (M,) bool, ``cols`` (M,) int64 and ``work`` (max(M, 6) + 5, max(M, 6)) are
    scratch.
    """
    m = b.shape[1]
    for i in range(m):
        acc = 0.0
        for j in range(6):
            acc += pinv[i, j] * wrench[j]
        f[i] = acc
    size = 0.0
    for j in range(6):
        size = max(size, abs(wrench[j]))
    residual = work[work.shape[0] - 4]  # the last three rows are _min_norm_lstsq's
    sol = work[work.shape[0] - 5]
    for i in range(m):
        pinned[i] = False
    for _ in range(m):
        beyond = False
        for i in range(m):
            tol = 1e-12 * (hi[i] - lo[i])
            if not pinned[i] and (f[i] > hi[i] + tol or f[i] < lo[i] - tol):
                beyond = True
        if not beyond:
            for i in range(m):
                f[i] = min(max(f[i], lo[i]), hi[i])
            return False
        # pin every thruster beyond a bound, re-solve the rest for what remains
        for j in range(6):
            residual[j] = wrench[j]
        nfree = 0
        for i in range(m):
            if not pinned[i]:
                if f[i] > hi[i]:
                    pinned[i] = True
                    f[i] = hi[i]
                elif f[i] < lo[i]:
                    pinned[i] = True
                    f[i] = lo[i]
            if pinned[i]:
                for j in range(6):
                    residual[j] -= b[j, i] * f[i]
            else:
                cols[nfree] = i
                nfree += 1
        if nfree == 0:
            break
        reach = 1e-9 * max(1e-12, size)
        if _min_norm_lstsq(b, cols, nfree, residual, sol, work, reach) > reach:
            break  # the free thrusters cannot finish the wrench: keep its direction instead
        for c in range(nfree):
            f[cols[c]] = sol[c]
    out = box_qp_from(b, wrench, lo, hi, weights, 1e-9, f)  # from the last pinned solution
    for i in range(m):
        f[i] = out[i]
    return True


@nb.njit(cache=True, error_model="numpy")
def redistribute_kernel(b, pinv, wrench, lo, hi, weights):
    """:func:`redistribute_into` returning a new (M,) array."""
    m = b.shape[1]
    f = np.empty(m)
    n6 = max(m, 6)
    pinned = np.empty(m, dtype=np.bool_)
    cols = np.empty(m, dtype=np.int64)
    redistribute_into(b, pinv, wrench, lo, hi, weights, f, pinned, cols, np.empty((n6 + 5, n6)))
    return f


def authority_signed(b, f_max, f_min=None, offset=None) -> np.ndarray:
    """(2, 6) largest pure force and torque along ``+e_k`` (row 0) and ``-e_k`` (row 1).

    ``max s`` with ``B f + w_0 = s e_k`` within the bounds, a linear programme per direction
    (scipy.optimize.linprog), so it holds for redundant and one-sided sets. ``offset`` (6,) is a
    wrench ``w_0`` the thrusters cannot change (a stuck valve's force; default none).
    """
    from scipy.optimize import linprog

    b = np.asarray(b, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    rhs = np.zeros(6) if offset is None else -np.asarray(offset, dtype=float)
    out = np.empty((2, 6))
    c = np.zeros(m + 1)
    c[-1] = -1.0
    box = list(zip(lo, hi, strict=True)) + [(0, None)]
    for sign_row, sign in enumerate((1.0, -1.0)):
        for k in range(6):
            e = np.zeros(6)
            e[k] = sign
            a_eq = np.hstack([b, -e[:, None]])
            res = linprog(c, A_eq=a_eq, b_eq=rhs, bounds=box, method="highs")
            out[sign_row, k] = max(float(res.x[-1]), 0.0) if res.status == 0 else 0.0
    return out


def authority_along(b, f_max, f_min, direction, offset=None) -> tuple[float, np.ndarray | None]:
    """``(s, f)``: the largest s with ``B f + w_0 = s d`` within the bounds, and its forces.

    One linear programme (scipy HiGHS) for one wrench direction d (6,); ``(0, None)`` when no
    positive s is feasible. ``offset`` is the fixed wrench ``w_0`` (default none).
    """
    from scipy.optimize import linprog

    b = np.asarray(b, dtype=float)
    m = b.shape[1]
    lo, hi = bounds(f_max, f_min, m)
    d = np.asarray(direction, dtype=float)
    c = np.zeros(m + 1)
    c[-1] = -1.0
    res = linprog(
        c,
        A_eq=np.hstack([b, -d[:, None]]),
        b_eq=np.zeros(6) if offset is None else -np.asarray(offset, dtype=float),
        bounds=list(zip(lo, hi, strict=True)) + [(0, None)],
        method="highs",
    )
    if res.status != 0:
        return 0.0, None
    return max(float(res.x[-1]), 0.0), res.x[:m]


def authority(b, f_max, f_min=None, offset=None) -> np.ndarray:
    """(6,) largest pure force [N] and torque [N m] per axis that is available both ways
    (``offset``: a fixed wrench, see :func:`authority_signed`)."""
    return authority_signed(b, f_max, f_min, offset).min(axis=0)


def runaway_force(directions_D, f_max, f_min=None) -> float:
    """Largest net force [N] any stuck combination of thrusters can give.

    The reachable net forces form a zonotope, whose farthest point is a vertex: each thruster
    at one of its bounds, chosen by the sign of ``u . t_i`` for the direction u of the answer.
    The sign patterns are the cells of the arrangement of the great circles ``u . t_i = 0``;
    each cell touches an intersection ``t_i x t_j``, so trying every sign of the circles through
    each intersection finds the maximum exactly in O(M^3) rather than 2^M.
    """
    t = np.asarray(directions_D, dtype=float)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    m = t.shape[0]
    lo, hi = bounds(f_max, f_min, m)
    cands = []
    for i in range(m):
        for j in range(i + 1, m):
            c = np.cross(t[i], t[j])
            norm = np.linalg.norm(c)
            if norm > 1e-9:
                cands += [c / norm, -c / norm]
    if not cands:  # all thrusters parallel
        cands = [t[0], -t[0]]
    best = 0.0
    for v in cands:
        s = t @ v
        loose = np.flatnonzero(np.abs(s) < 1e-9)
        base = np.where(s > 0, hi, lo)
        if loose.size > 16:
            raise ValueError("more than 16 thruster axes in one plane: runaway search refused")
        picks = ((np.arange(2**loose.size)[:, None] >> np.arange(loose.size)) & 1).astype(bool)
        f = np.tile(base, (picks.shape[0], 1))
        f[:, loose] = np.where(picks, hi[loose], lo[loose])
        best = max(best, float(np.max(np.linalg.norm(f @ t, axis=-1))))
    return best


def runaway_force_brute(directions_D, f_max, f_min=None) -> float:
    """:func:`runaway_force` by trying all 2^M vertices (M <= 16): the reference."""
    t = np.asarray(directions_D, dtype=float)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    m = t.shape[0]
    lo, hi = bounds(f_max, f_min, m)
    if m > 16:
        raise ValueError("vertex search is limited to 16 thrusters")
    upper = ((np.arange(2**m)[:, None] >> np.arange(m)) & 1).astype(bool)
    forces = np.where(upper, hi, lo) @ t
    return float(np.max(np.linalg.norm(forces, axis=-1)))
