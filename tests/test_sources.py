"""The files users bring, read in the right order: TIFF stacks (16-bit, ImageJ, OME), AVI, numbered image folders."""

import numpy as np
import pytest
from PIL import Image

from pipelines.sources import natural_key, open_source


def _levels(source) -> list[int]:
    """The grey level each frame carries at its centre (the frames below are flat, one level each)."""
    return [int(f[f.shape[0] // 2, f.shape[1] // 2]) for f in source]


def test_a_16_bit_tiff_stack_is_read_page_by_page_in_order_at_one_bit_depth(tmp_path):
    tifffile = pytest.importorskip("tifffile")
    levels = [100, 2000, 4000]  # a 12-bit camera: every page scaled by 4095, whatever its own maximum
    stack = np.stack([np.full((24, 32), v, np.uint16) for v in levels])
    tifffile.imwrite(tmp_path / "stack.tif", stack, photometric="minisblack")
    source = open_source(tmp_path / "stack.tif")
    assert source.kind == "TIFF stack" and len(source) == 3 and source.shape == (24, 32)
    assert source.frames is None  # one page a frame: read lazily
    assert _levels(source) == [round(v * 255 / 4095) for v in levels]


def test_imagej_and_ome_hyperstacks_give_their_time_series(tmp_path):
    tifffile = pytest.importorskip("tifffile")
    h = np.zeros((4, 2, 3, 16, 20), np.uint8)  # T Z C Y X: the first plane and channel of each time point
    h[:, 0, 0] = (10 * np.arange(1, 5))[:, None, None]
    tifffile.imwrite(tmp_path / "ij.tif", h, imagej=True, metadata={"axes": "TZCYX"})
    tifffile.imwrite(tmp_path / "x.ome.tif", h[:, 0], ome=True, metadata={"axes": "TCYX"})
    for name in ("ij.tif", "x.ome.tif"):
        source = open_source(tmp_path / name)
        assert len(source) == 4 and source.shape == (16, 20) and _levels(source) == [10, 20, 30, 40], name


def test_colour_tiff_and_a_damaged_one(tmp_path):
    tifffile = pytest.importorskip("tifffile")
    rgb = np.zeros((2, 8, 8, 3), np.uint8)
    rgb[1] = (30, 60, 90)
    tifffile.imwrite(tmp_path / "rgb.tif", rgb, photometric="rgb")
    assert _levels(open_source(tmp_path / "rgb.tif")) == [0, 60]
    (tmp_path / "bad.tif").write_bytes(b"II*\x00 not a tiff at all")
    with pytest.raises(ValueError, match="bad.tif: not a readable TIFF stack"):
        open_source(tmp_path / "bad.tif")


def test_an_avi_is_read_in_order(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = str(tmp_path / "clip.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 25, (32, 24), isColor=False)
    for v in (20, 80, 140, 200):
        writer.write(np.full((24, 32), v, np.uint8))
    writer.release()
    source = open_source(path)
    assert source.kind == "video" and len(source) == 4
    assert all(abs(a - b) <= 3 for a, b in zip(_levels(source), (20, 80, 140, 200)))


def test_a_numbered_folder_is_read_in_natural_order(tmp_path):
    for k in range(1, 11):  # f1.png ... f10.png: name order would put f10 second
        Image.fromarray(np.full((8, 8), 20 * k, np.uint8)).save(tmp_path / f"f{k}.png")
    (tmp_path / ".f0.png").write_bytes(b"hidden")  # a hidden file (a thumbnail cache) is no frame
    source = open_source(tmp_path)
    assert [p.name for p in source.files] == [f"f{k}.png" for k in range(1, 11)]
    assert _levels(source) == [20 * k for k in range(1, 11)]
    one = open_source(tmp_path / "f3.png")  # one image is a one-frame source
    assert one.kind == "image" and len(one) == 1 and _levels(one) == [60]


def test_natural_key_compares_numbers_as_numbers():
    names = ["img10.tif", "img9.tif", "IMG2.tif", "img1.tif", "a.tif"]
    assert sorted(names, key=natural_key) == ["a.tif", "img1.tif", "IMG2.tif", "img9.tif", "img10.tif"]


def test_sixteen_bit_folder_shares_one_white_level(tmp_path):
    for k, v in enumerate((500, 1000, 3000)):  # 12-bit frames whose own maxima would pick 10 and 12 bits
        Image.fromarray(np.full((8, 8), v, np.uint16)).save(tmp_path / f"frame_{k}.png")
    assert _levels(open_source(tmp_path)) == [round(v * 255 / 4095) for v in (500, 1000, 3000)]
