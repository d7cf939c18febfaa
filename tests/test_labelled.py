"""Labelled frames in the labelling tools' formats, and fine-tuning the detector on them."""

import json
import pathlib

import numpy as np
import pytest
from PIL import Image

from vision.detect.labelled import read_labelled

# a droplet spanning pixels 10..29 across and 8..27 down: corner-convention extent [10, 30) x [8, 28)
CORNERS = (10.0, 8.0, 30.0, 28.0)
# the same droplet in vision.conventions' centre convention (x, y, w, h)
EXPECTED = np.array([[9.5, 7.5, 20.0, 20.0]])
SHAPE = (48, 64)


def _image(path: pathlib.Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full(SHAPE, 120, np.uint8)).save(path)


def _yolo(folder: pathlib.Path, layout: str) -> None:
    x0, y0, x1, y1 = CORNERS
    h, w = SHAPE
    row = f"0 {(x0 + x1) / 2 / w} {(y0 + y1) / 2 / h} {(x1 - x0) / w} {(y1 - y0) / h}\n"
    if layout == "beside":
        _image(folder / "a.png")
        (folder / "a.txt").write_text(row)
    else:  # Darknet / Ultralytics: images/ and labels/
        _image(folder / "images" / "a.png")
        (folder / "labels").mkdir()
        (folder / "labels" / "a.txt").write_text(row)


def _labelme(folder: pathlib.Path, shape: str) -> None:
    _image(folder / "a.png")
    x0, y0, x1, y1 = CORNERS
    points = {
        "rectangle": [[x1, y1], [x0, y0]],  # drawn from either corner
        "circle": [[(x0 + x1) / 2, (y0 + y1) / 2], [x1, (y0 + y1) / 2]],
        "polygon": [[x0, (y0 + y1) / 2], [(x0 + x1) / 2, y0], [x1, (y0 + y1) / 2], [(x0 + x1) / 2, y1]],
    }[shape]
    doc = {"imagePath": "a.png", "imageHeight": SHAPE[0], "imageWidth": SHAPE[1]}
    doc["shapes"] = [{"label": "droplet", "shape_type": shape, "points": points}]
    (folder / "a.json").write_text(json.dumps(doc))


def _cvat(folder: pathlib.Path, shape: str) -> None:
    _image(folder / "images" / "a.png")
    x0, y0, x1, y1 = CORNERS
    element = {
        "box": f'<box label="droplet" xtl="{x0}" ytl="{y0}" xbr="{x1}" ybr="{y1}" occluded="0"/>',
        "ellipse": f'<ellipse label="droplet" cx="{(x0 + x1) / 2}" cy="{(y0 + y1) / 2}" rx="10" ry="10"/>',
        "polygon": f'<polygon label="droplet" points="{x0},{y0};{x1},{y0};{x1},{y1};{x0},{y1}"/>',
    }[shape]
    (folder / "annotations.xml").write_text(
        f'<?xml version="1.0"?><annotations><version>1.1</version>'
        f'<image id="0" name="a.png" width="{SHAPE[1]}" height="{SHAPE[0]}">{element}'
        '<points label="droplet" points="3,3"/></image></annotations>'
    )


@pytest.mark.parametrize(
    "make, kind",
    [
        (lambda d: _yolo(d, "beside"), "YOLO txt"),
        (lambda d: _yolo(d, "images/labels"), "YOLO txt"),
        (lambda d: _labelme(d, "rectangle"), "Labelme JSON"),
        (lambda d: _labelme(d, "circle"), "Labelme JSON"),
        (lambda d: _labelme(d, "polygon"), "Labelme JSON"),
        (lambda d: _cvat(d, "box"), "CVAT XML"),
        (lambda d: _cvat(d, "ellipse"), "CVAT XML"),
        (lambda d: _cvat(d, "polygon"), "CVAT XML"),
    ],
    ids=["yolo", "yolo-images-labels", "labelme-rect", "labelme-circle", "labelme-polygon", "cvat-box", "cvat-ellipse",
         "cvat-polygon"],
)  # fmt: skip
def test_every_format_gives_the_same_box_in_the_centre_convention(tmp_path, make, kind):
    make(tmp_path)
    frames, found = read_labelled(tmp_path)
    assert found == kind
    assert [f.name for f in frames] == ["a.png"]
    assert frames[0].image.shape == SHAPE and frames[0].image.dtype == np.uint8
    np.testing.assert_allclose(frames[0].boxes, EXPECTED, atol=1e-6)


def test_a_turned_ellipse_has_its_turned_bounding_box(tmp_path):
    _image(tmp_path / "a.png")
    (tmp_path / "annotations.xml").write_text(
        '<annotations><image name="a.png"><ellipse label="d" cx="20" cy="18" rx="10" ry="4" rotation="90"/>'
        "</image></annotations>"
    )
    (frame,), _ = read_labelled(tmp_path)
    np.testing.assert_allclose(frame.boxes, [[20 - 4 - 0.5, 18 - 10 - 0.5, 8, 20]], atol=1e-9)


def test_labels_keeps_only_the_named_shapes(tmp_path):
    _labelme(tmp_path, "rectangle")
    doc = json.loads((tmp_path / "a.json").read_text())
    doc["shapes"].append({"label": "dust", "shape_type": "circle", "points": [[50, 40], [52, 40]]})
    (tmp_path / "a.json").write_text(json.dumps(doc))
    assert len(read_labelled(tmp_path)[0][0].boxes) == 2
    np.testing.assert_allclose(read_labelled(tmp_path, labels=["droplet"])[0][0].boxes, EXPECTED)


def test_an_image_without_a_label_file_beside_labelled_ones_is_labelled_empty(tmp_path):
    _yolo(tmp_path, "beside")
    _image(tmp_path / "b.png")
    frames, _ = read_labelled(tmp_path)
    assert [f.name for f in frames] == ["a.png", "b.png"] and frames[1].boxes.shape == (0, 4)


def test_a_folder_without_labels_is_refused_by_name(tmp_path):
    _image(tmp_path / "a.png")
    with pytest.raises(ValueError, match="no labelled images"):
        read_labelled(tmp_path)


def test_finetune_writes_weights_the_pipelines_load_and_a_card(tmp_path):
    """Two iterations on two rendered frames: the weights load as a detector, the card says what was done."""
    from vision.conventions import yolo_labels
    from vision.detect import optics
    from vision.detect.detector import Detector
    from vision.detect.training import finetune

    data = tmp_path / "labelled"
    data.mkdir()
    for k in range(2):  # packed rimmed droplets, 60 px across: resampled to the detector's scale
        image, boxes = optics.packed_droplets(np.random.default_rng([7, k]), shape=(200, 200), diameter=60.0)
        Image.fromarray(image).save(data / f"f{k}.png")
        np.savetxt(data / f"f{k}.txt", yolo_labels(boxes, image.shape), fmt=["%d"] + ["%.6f"] * 4)
    out = tmp_path / "model"
    argv = [str(data), "--out", str(out), "--iters", "2", "--batch", "2", "--input", "128", "--synthetic", "2"]
    assert finetune.main([*argv, "--eval-every", "1", "--no-progress"]) == 0
    card = json.loads((out / "detector.json").read_text())
    assert card["iterations"] == 2 and set(card["ap50_after"]) == {"labelled"}
    assert card["scales"] == {"f0.png": pytest.approx(35 / 60, rel=0.15), "f1.png": pytest.approx(35 / 60, rel=0.15)}
    assert 0 <= card["ap50_before"]["labelled"] <= 1
    detector = Detector(weights=out / "detector.pt", backend="torch")
    assert detector([np.asarray(Image.open(data / "f0.png"))])[0].shape[1] == 5
    assert (out / "training.png").exists() and (out / "last.pt").exists()
