"""The output kernels (serialized_outputs.py, rotation.py): compiled == uncompiled.

With numba the kernels run compiled; without it (or with COOP_KINEMATICS_NO_NUMBA=1) the same
Python runs as it is. Both must give the same numbers: here the compiled kernel and its own
Python source run side by side on the same inputs, including every quaternion branch, NaN
and overflow. The estimator's and the validator's kernels are tested with their modules
(test/test_streams_estimator.py, test/test_streams_validation.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coop_kinematics.jit import numba_enabled
from coop_kinematics.rotation import quaternion_from_rotation, quaternion_to_rotation
from coop_kinematics.serialized_outputs import pack_outputs

pytestmark = pytest.mark.skipif(not numba_enabled(), reason="numba not in use: one mode only")


def _both(kernel):
    """The compiled kernel and its uncompiled Python source (under the same errstate)."""
    source = kernel.py_func

    def plain(*args):
        with np.errstate(all="ignore"):
            return source(*args)

    return kernel, plain


def test_quaternion_from_rotation_compiled_equals_python_on_every_branch():
    compiled, plain = _both(quaternion_from_rotation)
    rng = np.random.default_rng(2)
    rotations = [np.eye(4)[:3, :3], np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                 np.diag([-1.0, -1.0, 1.0])]  # the trace branch and the three axis branches
    for _ in range(200):
        x, y, z, w = rng.normal(size=4)
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        rotations.append(quaternion_to_rotation(x / norm, y / norm, z / norm, w / norm))
    for rotation in rotations:
        args = [float(v) for v in rotation.ravel()]
        qa, qb = compiled(*args), plain(*args)
        assert qa == qb
        assert qa[3] >= 0.0
        np.testing.assert_allclose(quaternion_to_rotation(*qa), rotation, atol=1e-14)


def test_pack_outputs_compiled_equals_python():
    compiled, plain = _both(pack_outputs)
    rng = np.random.default_rng(3)
    flat = np.concatenate([quaternion_to_rotation(0.1, 0.2, 0.3, math.sqrt(0.86)).ravel(),
                           rng.normal(size=10)])
    pose = np.eye(4)
    pose[:3, :3] = flat[:9].reshape(3, 3)
    flat = np.concatenate([pose.ravel(), flat[9:]])
    source = np.array([3, 7, 11, 16, 17, 18], dtype=np.intp)
    target = np.array([1, 2, 3, 8, 9, 10], dtype=np.intp)
    stamp_words = np.array([0, 6], dtype=np.intp)
    for values in (flat, np.where(np.arange(flat.size) == 17, np.inf, flat)):
        outs = []
        for kernel in (compiled, plain):
            doubles, words = np.zeros(12), np.zeros(8, dtype=np.uint32)
            ok = kernel(values, source, doubles, target, 0, 4, words, stamp_words, -2, 7)
            outs.append((ok, doubles, words))
        (ok_a, d_a, w_a), (ok_b, d_b, w_b) = outs
        assert ok_a == ok_b == bool(np.isfinite(values).all())
        np.testing.assert_array_equal(d_a, d_b)
        np.testing.assert_array_equal(w_a, w_b)
        if ok_a:
            assert w_a[0] == 2**32 - 2 and w_a[1] == 7  # sec -2 as int32, then nanosec
