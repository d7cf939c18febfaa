"""benchmarks.memory_floor's pull copy moves what the step's pull moves: plane k of node (y, x) from
(y - cy, x - cx), on the native lattice's plane layout."""

import numpy as np
import pytest

from lbm import native_build
from lbm.lattice import CX, CY
from lbm.native_lattice import aligned_zeros, plane_stride


def test_the_pull_copy_pulls_every_plane_from_its_neighbour():
    if native_build.compiler() is None:
        pytest.skip("no C compiler here")
    from benchmarks.memory_floor import _library, pull_copy_mlups

    ny, nx = 7, 37
    plane = plane_stride(ny * nx, 4)
    planes = aligned_zeros((36, plane), np.float32)
    planes[:18] = np.random.default_rng(1).random((18, plane), np.float32)
    _library().pull_copy(planes.ctypes.data, planes.ctypes.data + 18 * plane * 4, ny, nx, plane, 2)
    src = planes[:18, : ny * nx].reshape(18, ny, nx)
    dst = planes[18:, : ny * nx].reshape(18, ny, nx)
    for k in range(18):
        i = k % 9
        expected = np.roll(src[k], (CY[i], CX[i]), axis=(0, 1))  # f(y, x) = src(y - cy, x - cx)
        np.testing.assert_array_equal(dst[k, 1:-1, 1:-1], expected[1:-1, 1:-1])
    assert pull_copy_mlups((ny, nx), steps=2, repeats=1) > 0
    assert pull_copy_mlups((ny, nx), steps=2, repeats=1, in_place=False) > 0
