"""Scalar-loop kernel of :meth:`coop_kinematics.cooperation.Cooperation.combine` (fast path).

The same method and the same work-array layout as ``Cooperation._combine_chunk`` (see its
docstring; relations in the docstring of :mod:`coop_kinematics.cooperation`), written as
explicit loops over scalars so that numba compiles it into straight machine code. Without
numba (or with ``COOP_KINEMATICS_NO_NUMBA=1``) :mod:`coop_kinematics.cooperation` uses its
numpy path instead; the two agree to rounding (test/test_cooperation_core.py).

Inputs are the robots' flat evaluator outputs (``FastEvaluator.evaluate_flat``): tool
quantities in the tool robot's base, part quantities in the part robot's base; ``rb``/``pb``
are the tool base's rotation/position in the part base. One output row holds, flat:
pose (4, 4) {T} in {S}; ``res`` (2, 6, n + 1): half 0 ``[J | twist]``, half 1
``[J_dot | accel]``, in {S}; ``vecs`` (4, 3): S p_TS, R_S^T (v_T - v_S), twist_part linear
and angular (in {T}). Functions: ``flat_core`` (one row, scratch given), ``flat_one``
(one state), ``fields_batch`` (N states from KinematicStateBatch-like field arrays).
Everything is indexed in place, without per-state array views or allocations (those,
not the arithmetic, dominate the cost of a small numba kernel).

This module imports nothing from ROS.
"""

from __future__ import annotations

import numpy as np

__all__ = ["compiled_kernels", "fields_batch", "flat_core", "flat_one"]


def flat_core(bt, bs, nt, npart, rb, pb, out, row, w):
    """The kernel on flat arrays (no views, no allocation: cheap to call per state).

    ``bt``/``bs`` (40 + 18 n,): a robot's flat evaluator output (layout of
    :func:`coop_kinematics.kinematics.codegen.field_layout`: pose 16, jacobian 6n,
    jacobian_local 6n, jacobian_dot 6n, twist, twist_local, accel, accel_local 6 each).
    ``out[row]`` (16 + 12 (n + 1) + 12,): pose (4x4 row-major), res (2, 6, n + 1)
    row-major, vecs (4, 3) row-major. ``w``: scratch of 12 (n + 1) floats.
    """
    n = nt + npart
    k = n + 1
    jt0 = 16
    jdt0 = 16 + 12 * nt
    twt0 = 16 + 18 * nt
    js0 = 16
    jds0 = 16 + 12 * npart
    tws0 = 16 + 18 * npart
    res0 = 16
    vec0 = 16 + 12 * k
    # tool pose in the part robot's base
    r00 = rb[0, 0] * bt[0] + rb[0, 1] * bt[4] + rb[0, 2] * bt[8]
    r01 = rb[0, 0] * bt[1] + rb[0, 1] * bt[5] + rb[0, 2] * bt[9]
    r02 = rb[0, 0] * bt[2] + rb[0, 1] * bt[6] + rb[0, 2] * bt[10]
    r10 = rb[1, 0] * bt[0] + rb[1, 1] * bt[4] + rb[1, 2] * bt[8]
    r11 = rb[1, 0] * bt[1] + rb[1, 1] * bt[5] + rb[1, 2] * bt[9]
    r12 = rb[1, 0] * bt[2] + rb[1, 1] * bt[6] + rb[1, 2] * bt[10]
    r20 = rb[2, 0] * bt[0] + rb[2, 1] * bt[4] + rb[2, 2] * bt[8]
    r21 = rb[2, 0] * bt[1] + rb[2, 1] * bt[5] + rb[2, 2] * bt[9]
    r22 = rb[2, 0] * bt[2] + rb[2, 1] * bt[6] + rb[2, 2] * bt[10]
    d0 = pb[0] + rb[0, 0] * bt[3] + rb[0, 1] * bt[7] + rb[0, 2] * bt[11] - bs[3]
    d1 = pb[1] + rb[1, 0] * bt[3] + rb[1, 1] * bt[7] + rb[1, 2] * bt[11] - bs[7]
    d2 = pb[2] + rb[2, 0] * bt[3] + rb[2, 1] * bt[7] + rb[2, 2] * bt[11] - bs[11]
    # work array w[h, r, c] = w[h * 6k + r * k + c]: [J_T, -J_S, V_T - V_S] and derivative
    for blk in range(2):
        o = 3 * blk
        for i in range(3):
            r = o + i
            for c in range(nt):
                a = 0.0
                b = 0.0
                for m in range(3):
                    a += rb[i, m] * bt[jt0 + (o + m) * nt + c]
                    b += rb[i, m] * bt[jdt0 + (o + m) * nt + c]
                w[r * k + c] = a
                w[6 * k + r * k + c] = b
            a = 0.0
            b = 0.0
            for m in range(3):
                a += rb[i, m] * bt[twt0 + o + m]
                b += rb[i, m] * bt[twt0 + 12 + o + m]
            w[r * k + n] = a - bs[tws0 + r]
            w[6 * k + r * k + n] = b - bs[tws0 + 12 + r]
            for c in range(nt, n):
                w[r * k + c] = -bs[js0 + r * npart + c - nt]
                w[6 * k + r * k + c] = -bs[jds0 + r * npart + c - nt]
    dv0 = w[n]
    dv1 = w[k + n]
    dv2 = w[2 * k + n]
    # -P(d) S adds {d x} S_ang to the part's columns; -Pdot S adds {dv x} S_ang (half 1)
    for c in range(nt, k):
        if c < n:
            x0 = bs[js0 + 3 * npart + c - nt]
            x1 = bs[js0 + 4 * npart + c - nt]
            x2 = bs[js0 + 5 * npart + c - nt]
            y0 = bs[jds0 + 3 * npart + c - nt]
            y1 = bs[jds0 + 4 * npart + c - nt]
            y2 = bs[jds0 + 5 * npart + c - nt]
        else:
            x0 = bs[tws0 + 3]
            x1 = bs[tws0 + 4]
            x2 = bs[tws0 + 5]
            y0 = bs[tws0 + 15]
            y1 = bs[tws0 + 16]
            y2 = bs[tws0 + 17]
        w[c] += d1 * x2 - d2 * x1
        w[k + c] += d2 * x0 - d0 * x2
        w[2 * k + c] += d0 * x1 - d1 * x0
        h = 6 * k
        w[h + c] += d1 * y2 - d2 * y1
        w[h + k + c] += d2 * y0 - d0 * y2
        w[h + 2 * k + c] += d0 * y1 - d1 * y0
        w[h + c] += dv1 * x2 - dv2 * x1
        w[h + k + c] += dv2 * x0 - dv0 * x2
        w[h + 2 * k + c] += dv0 * x1 - dv1 * x0
    # d/dt (R_S^T X) = R_S^T (Xdot - {w_S x} X), per 3-row block
    ws0 = bs[tws0 + 3]
    ws1 = bs[tws0 + 4]
    ws2 = bs[tws0 + 5]
    for c in range(k):
        for o in range(0, 6, 3):
            x0 = w[o * k + c]
            x1 = w[(o + 1) * k + c]
            x2 = w[(o + 2) * k + c]
            h = 6 * k
            w[h + o * k + c] -= ws1 * x2 - ws2 * x1
            w[h + (o + 1) * k + c] -= ws2 * x0 - ws0 * x2
            w[h + (o + 2) * k + c] -= ws0 * x1 - ws1 * x0
    # R_S^T on every 3-row block: res[h, o + i, c] = sum_m R_S[m, i] w[h, o + m, c]
    for hh in range(2):
        for o in range(0, 6, 3):
            for i in range(3):
                s0 = bs[i]
                s1 = bs[4 + i]
                s2 = bs[8 + i]
                base = hh * 6 * k
                for c in range(k):
                    out[row, res0 + base + (o + i) * k + c] = (
                        s0 * w[base + o * k + c] + s1 * w[base + (o + 1) * k + c]
                        + s2 * w[base + (o + 2) * k + c])
    # tool angular velocity in the part base; the part seen from the tool (world vectors)
    wt0 = rb[0, 0] * bt[twt0 + 3] + rb[0, 1] * bt[twt0 + 4] + rb[0, 2] * bt[twt0 + 5]
    wt1 = rb[1, 0] * bt[twt0 + 3] + rb[1, 1] * bt[twt0 + 4] + rb[1, 2] * bt[twt0 + 5]
    wt2 = rb[2, 0] * bt[twt0 + 3] + rb[2, 1] * bt[twt0 + 4] + rb[2, 2] * bt[twt0 + 5]
    pl0 = wt1 * d2 - wt2 * d1 - dv0
    pl1 = wt2 * d0 - wt0 * d2 - dv1
    pl2 = wt0 * d1 - wt1 * d0 - dv2
    pa0 = ws0 - wt0
    pa1 = ws1 - wt1
    pa2 = ws2 - wt2
    for i in range(3):
        s0 = bs[i]
        s1 = bs[4 + i]
        s2 = bs[8 + i]
        if i == 0:
            t0, t1, t2 = r00, r10, r20
        elif i == 1:
            t0, t1, t2 = r01, r11, r21
        else:
            t0, t1, t2 = r02, r12, r22
        p_i = s0 * d0 + s1 * d1 + s2 * d2
        out[row, vec0 + i] = p_i
        out[row, vec0 + 3 + i] = s0 * dv0 + s1 * dv1 + s2 * dv2
        out[row, vec0 + 6 + i] = t0 * pl0 + t1 * pl1 + t2 * pl2
        out[row, vec0 + 9 + i] = t0 * pa0 + t1 * pa1 + t2 * pa2
        out[row, 4 * i] = s0 * r00 + s1 * r10 + s2 * r20
        out[row, 4 * i + 1] = s0 * r01 + s1 * r11 + s2 * r21
        out[row, 4 * i + 2] = s0 * r02 + s1 * r12 + s2 * r22
        out[row, 4 * i + 3] = p_i
        out[row, 12 + i] = 0.0
    out[row, 15] = 1.0


def flat_one(bt, bs, nt, npart, rb, pb, out):
    """:func:`flat_core` for one state: ``out`` (1, 16 + 12 (n + 1) + 12)."""
    _core(bt, bs, nt, npart, rb, pb, out, 0, np.empty(12 * (nt + npart + 1)))


def fields_batch(pose_t, tw_t, ac_t, j_t, jd_t, pose_s, tw_s, ac_s, j_s, jd_s, rb, pb, out):
    """:func:`flat_core` over N states given as KinematicStateBatch-like field arrays
    (pose (N, 4, 4), twist, accel (N, 6), jacobian, jacobian_dot (N, 6, n)) of each robot;
    ``out`` (N, 16 + 12 (n + 1) + 12)."""
    nt = j_t.shape[2]
    npart = j_s.shape[2]
    bt = np.zeros(40 + 18 * nt)
    bs = np.zeros(40 + 18 * npart)
    w = np.empty(12 * (nt + npart + 1))
    for s in range(pose_t.shape[0]):
        for i in range(4):
            for j in range(4):
                bt[4 * i + j] = pose_t[s, i, j]
                bs[4 * i + j] = pose_s[s, i, j]
        for r in range(6):
            for c in range(nt):
                bt[16 + r * nt + c] = j_t[s, r, c]
                bt[16 + 12 * nt + r * nt + c] = jd_t[s, r, c]
            for c in range(npart):
                bs[16 + r * npart + c] = j_s[s, r, c]
                bs[16 + 12 * npart + r * npart + c] = jd_s[s, r, c]
            bt[16 + 18 * nt + r] = tw_t[s, r]
            bt[28 + 18 * nt + r] = ac_t[s, r]
            bs[16 + 18 * npart + r] = tw_s[s, r]
            bs[28 + 18 * npart + r] = ac_s[s, r]
        _core(bt, bs, nt, npart, rb, pb, out, s, w)


_core = flat_core  # what the kernels call: the compiled version once compiled
_COMPILED: tuple | None = None


def compiled_kernels():
    """``(flat_one, fields_batch)`` compiled with numba (cache=True), built once."""
    global _COMPILED, _core
    if _COMPILED is None:
        from numba import njit

        _core = njit(cache=True)(flat_core)
        _COMPILED = (njit(cache=True)(flat_one), njit(cache=True)(fields_batch))
    return _COMPILED
