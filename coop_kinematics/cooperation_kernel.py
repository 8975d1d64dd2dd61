"""Scalar-loop kernel of :meth:`coop_kinematics.cooperation.Cooperation.combine` (fast path).

The same method and the same work-array layout as ``Cooperation._combine_chunk`` (see its
docstring; relations in the docstring of :mod:`coop_kinematics.cooperation`), written as
explicit loops over scalars so that numba compiles it into straight machine code. Without
numba (or with ``COOP_KINEMATICS_NO_NUMBA=1``) :mod:`coop_kinematics.cooperation` uses its
numpy path instead; the two agree to rounding (test/test_cooperation_core.py).

``combine_one(pose_t, tw_t, ac_t, j_t, jd_t, pose_s, tw_s, ac_s, j_s, jd_s, rb, pb, pose,
res, vecs)``: tool quantities in the tool robot's base, part quantities in the part robot's
base, ``rb``/``pb`` the tool base's rotation/position in the part base. Writes ``pose``
(4, 4) {T} in {S}; ``res`` (2, 6, n + 1): half 0 ``[J | twist]``, half 1
``[J_dot | accel]``, in {S}; ``vecs`` (4, 3): S p_TS, R_S^T (v_T - v_S), twist_part linear
and angular (in {T}). ``combine_batch`` runs it over N states (leading axis everywhere).

This module imports nothing from ROS.
"""

from __future__ import annotations

import numpy as np

__all__ = ["combine_batch", "combine_flat", "combine_one", "compiled_kernels"]


def combine_one(pose_t, tw_t, ac_t, j_t, jd_t, pose_s, tw_s, ac_s, j_s, jd_s, rb, pb,
                pose, res, vecs):
    """One state; see the module docstring."""
    n = j_t.shape[1] + j_s.shape[1]
    _work(pose_t, tw_t, ac_t, j_t, jd_t, pose_s, tw_s, ac_s, j_s, jd_s, rb, pb,
          pose, res, vecs, np.empty((3, 3)), np.empty(3), np.empty((2, 6, n + 1)),
          np.empty(3))


def _combine_work(pose_t, tw_t, ac_t, j_t, jd_t, pose_s, tw_s, ac_s, j_s, jd_s, rb, pb,
                  pose, res, vecs, rt, d, w, wt):
    """:func:`combine_one` with caller-provided scratch arrays rt (3, 3), d (3),
    w (2, 6, n + 1), wt (3)."""
    nt = j_t.shape[1]
    n = nt + j_s.shape[1]
    for i in range(3):
        acc = pb[i]
        for m in range(3):
            acc += rb[i, m] * pose_t[m, 3]
        d[i] = acc - pose_s[i, 3]
        for j in range(3):
            acc = 0.0
            for m in range(3):
                acc += rb[i, m] * pose_t[m, j]
            rt[i, j] = acc
    # work array in the part robot's base: [J_T, -J_S, V_T - V_S] and its derivative
    for blk in range(2):
        o = 3 * blk
        for i in range(3):
            r = o + i
            for c in range(nt):
                a = 0.0
                b = 0.0
                for m in range(3):
                    a += rb[i, m] * j_t[o + m, c]
                    b += rb[i, m] * jd_t[o + m, c]
                w[0, r, c] = a
                w[1, r, c] = b
            a = 0.0
            b = 0.0
            for m in range(3):
                a += rb[i, m] * tw_t[o + m]
                b += rb[i, m] * ac_t[o + m]
            w[0, r, n] = a - tw_s[r]
            w[1, r, n] = b - ac_s[r]
            for c in range(nt, n):
                w[0, r, c] = -j_s[r, c - nt]
                w[1, r, c] = -jd_s[r, c - nt]
    dv0 = w[0, 0, n]
    dv1 = w[0, 1, n]
    dv2 = w[0, 2, n]
    d0 = d[0]
    d1 = d[1]
    d2 = d[2]
    # -P(d) S adds {d x} S_ang to the part's columns; -Pdot S adds {dv x} S_ang (half 1)
    for c in range(nt, n + 1):
        if c < n:
            x0 = j_s[3, c - nt]
            x1 = j_s[4, c - nt]
            x2 = j_s[5, c - nt]
            y0 = jd_s[3, c - nt]
            y1 = jd_s[4, c - nt]
            y2 = jd_s[5, c - nt]
        else:
            x0 = tw_s[3]
            x1 = tw_s[4]
            x2 = tw_s[5]
            y0 = ac_s[3]
            y1 = ac_s[4]
            y2 = ac_s[5]
        w[0, 0, c] += d1 * x2 - d2 * x1
        w[0, 1, c] += d2 * x0 - d0 * x2
        w[0, 2, c] += d0 * x1 - d1 * x0
        w[1, 0, c] += d1 * y2 - d2 * y1
        w[1, 1, c] += d2 * y0 - d0 * y2
        w[1, 2, c] += d0 * y1 - d1 * y0
        w[1, 0, c] += dv1 * x2 - dv2 * x1
        w[1, 1, c] += dv2 * x0 - dv0 * x2
        w[1, 2, c] += dv0 * x1 - dv1 * x0
    # d/dt (R_S^T X) = R_S^T (Xdot - {w_S x} X), per 3-row block
    ws0 = tw_s[3]
    ws1 = tw_s[4]
    ws2 = tw_s[5]
    for c in range(n + 1):
        for o in (0, 3):
            x0 = w[0, o, c]
            x1 = w[0, o + 1, c]
            x2 = w[0, o + 2, c]
            w[1, o, c] -= ws1 * x2 - ws2 * x1
            w[1, o + 1, c] -= ws2 * x0 - ws0 * x2
            w[1, o + 2, c] -= ws0 * x1 - ws1 * x0
    # R_S^T on every 3-row block
    for h in range(2):
        for o in (0, 3):
            for i in range(3):
                for c in range(n + 1):
                    acc = 0.0
                    for m in range(3):
                        acc += pose_s[m, i] * w[h, o + m, c]
                    res[h, o + i, c] = acc
    for i in range(3):
        acc = 0.0
        for m in range(3):
            acc += rb[i, m] * tw_t[3 + m]
        wt[i] = acc
    # the part seen from the tool, world vectors: w_T x d - dv and w_S - w_T
    pl0 = wt[1] * d2 - wt[2] * d1 - dv0
    pl1 = wt[2] * d0 - wt[0] * d2 - dv1
    pl2 = wt[0] * d1 - wt[1] * d0 - dv2
    pa0 = ws0 - wt[0]
    pa1 = ws1 - wt[1]
    pa2 = ws2 - wt[2]
    for i in range(3):
        vecs[0, i] = pose_s[0, i] * d0 + pose_s[1, i] * d1 + pose_s[2, i] * d2
        vecs[1, i] = pose_s[0, i] * dv0 + pose_s[1, i] * dv1 + pose_s[2, i] * dv2
        vecs[2, i] = rt[0, i] * pl0 + rt[1, i] * pl1 + rt[2, i] * pl2
        vecs[3, i] = rt[0, i] * pa0 + rt[1, i] * pa1 + rt[2, i] * pa2
        for j in range(3):
            pose[i, j] = pose_s[0, i] * rt[0, j] + pose_s[1, i] * rt[1, j] \
                + pose_s[2, i] * rt[2, j]
        pose[i, 3] = vecs[0, i]
        pose[3, i] = 0.0
    pose[3, 3] = 1.0


def combine_batch(pose_t, tw_t, ac_t, j_t, jd_t, pose_s, tw_s, ac_s, j_s, jd_s, rb, pb,
                  pose, res, vecs):
    """:func:`combine_one` over the leading axis of every array but ``rb``, ``pb``."""
    n = j_t.shape[2] + j_s.shape[2]
    rt = np.empty((3, 3))
    d = np.empty(3)
    w = np.empty((2, 6, n + 1))
    wt = np.empty(3)
    for s in range(pose_t.shape[0]):
        _work(pose_t[s], tw_t[s], ac_t[s], j_t[s], jd_t[s], pose_s[s], tw_s[s], ac_s[s],
              j_s[s], jd_s[s], rb, pb, pose[s], res[s], vecs[s], rt, d, w, wt)


def combine_flat(buf_t, buf_s, nt, npart, rb, pb, out):
    """:func:`combine_one` from the two robots' flat evaluator buffers.

    ``buf_t``/``buf_s``: the flat outputs of ``FastEvaluator.evaluate_flat`` (layout of
    :func:`coop_kinematics.kinematics.codegen.field_layout`: pose 16, jacobian 6n,
    jacobian_local 6n, jacobian_dot 6n, twist 6, twist_local 6, accel 6, accel_local 6).
    ``out`` (16 + 12 (n + 1) + 12,): pose, res, vecs of :func:`combine_one`, flat.
    """
    n = nt + npart
    jt0 = 16
    jdt0 = 16 + 12 * nt
    twt0 = 16 + 18 * nt
    js0 = 16
    jds0 = 16 + 12 * npart
    tws0 = 16 + 18 * npart
    _work(buf_t[0:16].reshape((4, 4)), buf_t[twt0:twt0 + 6], buf_t[twt0 + 12:twt0 + 18],
          buf_t[jt0:jt0 + 6 * nt].reshape((6, nt)), buf_t[jdt0:jdt0 + 6 * nt].reshape((6, nt)),
          buf_s[0:16].reshape((4, 4)), buf_s[tws0:tws0 + 6], buf_s[tws0 + 12:tws0 + 18],
          buf_s[js0:js0 + 6 * npart].reshape((6, npart)),
          buf_s[jds0:jds0 + 6 * npart].reshape((6, npart)), rb, pb,
          out[0:16].reshape((4, 4)), out[16:16 + 12 * (n + 1)].reshape((2, 6, n + 1)),
          out[16 + 12 * (n + 1):28 + 12 * (n + 1)].reshape((4, 3)),
          np.empty((3, 3)), np.empty(3), np.empty((2, 6, n + 1)), np.empty(3))


_work = _combine_work  # what the kernels call: the compiled version once compiled
_COMPILED: tuple | None = None


def compiled_kernels():
    """``(combine_one, combine_batch, combine_flat)`` compiled with numba (cache=True), once."""
    global _COMPILED, _work
    if _COMPILED is None:
        from numba import njit

        _work = njit(cache=True)(_combine_work)
        _COMPILED = (njit(cache=True)(combine_one), njit(cache=True)(combine_batch),
                     njit(cache=True)(combine_flat))
    return _COMPILED
