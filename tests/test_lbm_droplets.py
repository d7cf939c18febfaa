"""Ground truth from the phase field: centroids, shapes, identities, lineage."""

import numpy as np
import pytest
from conftest import tanh_ellipse

from lbm.droplets import label_droplets
from lbm.identity import IdentityTracker
from lbm.render import CONTINUOUS_LEVEL, DISPERSED_LEVEL, WALL_LEVEL, render_frame


@pytest.mark.parametrize(
    "cx, cy, a, b, angle",
    [
        (40.3, 30.7, 12, 12, 0.0),
        (51.77, 28.15, 16, 9, 0.0),
        (44.5, 33.25, 15, 8, 0.6),
    ],
)
def test_centroid_of_analytic_droplet_is_within_005_px(cx, cy, a, b, angle):
    phi = tanh_ellipse((64, 96), cx, cy, a, b, angle)
    _, t = label_droplets(phi)
    assert len(t) == 1
    assert abs(t["cx"][0] - cx) < 0.05 and abs(t["cy"][0] - cy) < 0.05


def test_shape_measures_of_an_ellipse():
    phi = tanh_ellipse((64, 96), 48, 32, 18, 9)
    _, t = label_droplets(phi)
    assert t["aspect"][0] == pytest.approx(2.0, rel=0.05)
    assert t["area"][0] == pytest.approx(np.pi * 18 * 9, rel=0.03)
    assert t["w"][0] == pytest.approx(36, abs=1) and t["h"][0] == pytest.approx(18, abs=1)
    # box edges: x is the left edge of the leftmost inside node
    assert t["x"][0] == pytest.approx(48 - 18, abs=1)


def test_walls_and_edges():
    phi = tanh_ellipse((40, 60), 3, 20, 8, 8)  # cut by the left edge
    solid = np.zeros_like(phi, bool)
    solid[:, 30:] = True
    phi[:, 30:] = 1.0  # a wall region reading +1 is not a droplet
    _, t = label_droplets(phi, solid)
    assert len(t) == 1 and t["cut"][0]


def _two(shape, c1, c2, r=8):
    return np.maximum(tanh_ellipse(shape, *c1, r, r), tanh_ellipse(shape, *c2, r, r))


def test_translated_field_keeps_identities():
    shape = (60, 120)
    tr = IdentityTracker()
    ids = []
    for k in range(5):
        phi = _two(shape, (20 + 3 * k, 20), (60 + 3 * k, 35))
        labels, t = label_droplets(phi)
        ev = tr.update(k, labels, t)
        order = np.argsort(t["cx"])
        ids.append(tuple(t["droplet_id"][order]))
        if k:
            assert len(ev) == 0
    assert len(set(ids)) == 1


def test_split_field_records_breakup_with_parent():
    shape = (60, 120)
    tr = IdentityTracker()
    labels, t0 = label_droplets(tanh_ellipse(shape, 60, 30, 24, 10))
    tr.update(0, labels, t0)
    parent = t0["droplet_id"][0]
    labels, t1 = label_droplets(_two(shape, (46, 30), (74, 30), r=9))
    ev = tr.update(1, labels, t1)
    assert len(t1) == 2
    assert np.all(t1["parent_id"] == parent)
    assert set(t1["droplet_id"]).isdisjoint({parent})
    kinds = [e["kind"] for e in ev]
    assert kinds == [b"breakup"] and ev[0]["droplet_id"] == parent


def test_merge_and_exit_events():
    shape = (60, 120)
    tr = IdentityTracker()
    labels, t0 = label_droplets(_two(shape, (50, 30), (70, 30), r=9))
    tr.update(0, labels, t0)
    labels, t1 = label_droplets(tanh_ellipse(shape, 60, 30, 22, 10))
    ev = tr.update(1, labels, t1)
    assert [e["kind"] for e in ev] == [b"merge"]
    labels, t2 = label_droplets(-np.ones(shape))
    ev = tr.update(2, labels, t2)
    assert [e["kind"] for e in ev] == [b"exit"]


def test_render_mapping():
    phi = np.array([[-1.0, 0.0, 1.0]])
    img = render_frame(phi, solid=np.array([[False, False, True]]))
    assert img.dtype == np.uint8
    assert img[0, 0] == CONTINUOUS_LEVEL and img[0, 2] == WALL_LEVEL
    assert img[0, 1] == round((CONTINUOUS_LEVEL + DISPERSED_LEVEL) / 2)


def test_interface_debris_below_min_area_is_not_a_droplet():
    phi = tanh_ellipse((40, 60), 20, 20, 8, 8)
    phi[5, 50] = phi[5, 51] = 0.5  # a 2-node speck
    _, t = label_droplets(phi)
    assert len(t) == 1
