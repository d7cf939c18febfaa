"""Frames a user labelled, in the formats labelling tools export: YOLO txt, Labelme JSON, CVAT XML.

:func:`read_labelled` reads a folder of images with their labels and
returns each image (grey uint8) with its droplets' boxes ``x, y, w, h`` in
px, pixel centres at integers (vision.conventions). The formats, found by
what the folder holds:

- **CVAT** ("CVAT for images 1.1" export): an ``annotations.xml`` holding
  ``<image name=...>`` elements with ``<box xtl ytl xbr ybr>``,
  ``<ellipse cx cy rx ry [rotation]>`` or ``<polygon points="x,y;...">``;
  the images beside it or in an ``images/`` folder;
- **Labelme**: one ``.json`` per image (``imagePath``, ``shapes`` of
  ``shape_type`` rectangle, circle (centre and a point on the rim),
  polygon or ellipse);
- **YOLO** (Darknet / Ultralytics): one ``.txt`` per image, rows ``class cx
  cy w h`` normalised to the image, beside the image or in a ``labels/``
  folder beside an ``images/`` one. An image with no label file is taken as
  labelled empty only where other images have label files.

Labelme and CVAT give coordinates from the image's top-left *corner* (a
pixel spans [i, i + 1)), YOLO's normalised ones too: each is shifted by half
a pixel into the centre convention. ``labels`` keeps only the shapes of
those label names (default: every shape is a droplet).
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from ..conventions import DARKNET_SHIFT, IMAGE_SUFFIXES, as_grey

CVAT_FILE = "annotations.xml"


@dataclasses.dataclass
class Labelled:
    """One labelled frame: ``name`` (file name), ``image`` (grey uint8), ``boxes`` (N, 4) x, y, w, h px."""

    name: str
    image: np.ndarray
    boxes: np.ndarray


def read_labelled(folder, labels=None) -> tuple[list[Labelled], str]:
    """(labelled frames in name order, format name) of a folder: CVAT, Labelme or YOLO (module docstring).

    Raises ValueError naming the folder when it holds no labelled image.
    """
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder of labelled images")
    keep = None if labels is None else set(labels)
    if (folder / CVAT_FILE).exists():
        frames, kind = _cvat(folder / CVAT_FILE, keep), "CVAT XML"
    elif _labelme_files(folder):
        frames, kind = [_labelme(p, keep) for p in _labelme_files(folder)], "Labelme JSON"
    else:
        frames, kind = _yolo(folder), "YOLO txt"
    if not frames:
        raise ValueError(
            f"{folder}: no labelled images (an {CVAT_FILE}, Labelme .json files, or YOLO .txt files beside "
            "the images or in labels/)"
        )
    return sorted(frames, key=lambda f: f.name), kind


def _read_image(path: pathlib.Path) -> np.ndarray:
    from PIL import Image

    if not path.exists():
        raise ValueError(f"{path}: labelled image not found")
    try:
        with Image.open(path) as im:
            return as_grey(np.asarray(im))
    except OSError as exc:
        raise ValueError(f"{path}: not an image ({exc})") from None


def _corner_boxes(x0, y0, x1, y1) -> np.ndarray:
    """Boxes from corner-convention extents (a pixel spans [i, i + 1)) in the centre convention."""
    x0, x1 = np.minimum(x0, x1), np.maximum(x0, x1)
    y0, y1 = np.minimum(y0, y1), np.maximum(y0, y1)
    return np.stack([x0 - DARKNET_SHIFT, y0 - DARKNET_SHIFT, x1 - x0, y1 - y0], -1).reshape(-1, 4)


def _ellipse_extent(cx, cy, rx, ry, degrees=0.0):
    """(x0, y0, x1, y1) of an ellipse's bounding box, turned by ``degrees``."""
    t = math.radians(degrees)
    hw = math.hypot(rx * math.cos(t), ry * math.sin(t))
    hh = math.hypot(rx * math.sin(t), ry * math.cos(t))
    return cx - hw, cy - hh, cx + hw, cy + hh


def _points_extent(points):
    p = np.asarray(points, float).reshape(-1, 2)
    return p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()


def _boxes(extents) -> np.ndarray:
    e = np.asarray(extents, float).reshape(-1, 4)
    return _corner_boxes(e[:, 0], e[:, 1], e[:, 2], e[:, 3])


# --- CVAT ---------------------------------------------------------------------------------------


def _cvat(path: pathlib.Path, keep) -> list[Labelled]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not CVAT XML ({exc})") from None
    out = []
    for image in root.iter("image"):
        name = image.get("name", "")
        extents = []
        for shape in image:
            if keep is not None and shape.get("label") not in keep:
                continue
            extents.extend(_cvat_extent(path, name, shape))
        where = path.parent / name
        if not where.exists() and (path.parent / "images" / pathlib.Path(name).name).exists():
            where = path.parent / "images" / pathlib.Path(name).name
        out.append(Labelled(pathlib.Path(name).name, _read_image(where), _boxes(extents)))
    return out


def _cvat_extent(path, name, shape) -> list:
    def number(key, default=None):
        value = shape.get(key, default)
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: image {name}: <{shape.tag}> has no number {key}={value!r}") from None

    if shape.tag == "box":
        return [(number("xtl"), number("ytl"), number("xbr"), number("ybr"))]
    if shape.tag == "ellipse":
        return [_ellipse_extent(number("cx"), number("cy"), number("rx"), number("ry"), number("rotation", 0.0))]
    if shape.tag in ("polygon", "polyline"):
        try:
            points = [tuple(map(float, p.split(","))) for p in shape.get("points", "").split(";") if p]
        except ValueError:
            raise ValueError(f"{path}: image {name}: <{shape.tag}> points are not x,y;x,y") from None
        return [_points_extent(points)] if points else []
    return []  # points, tags, skeletons: not a droplet's outline


# --- Labelme ------------------------------------------------------------------------------------


def _labelme_files(folder: pathlib.Path) -> list[pathlib.Path]:
    out = []
    for p in sorted(folder.glob("*.json")):
        try:
            doc = json.loads(p.read_text())
        except (ValueError, UnicodeDecodeError):
            continue
        if isinstance(doc, dict) and "shapes" in doc:
            out.append(p)
    return out


def _labelme(path: pathlib.Path, keep) -> Labelled:
    doc = json.loads(path.read_text())
    image_path = path.parent / doc.get("imagePath", "")
    if not doc.get("imagePath") or not image_path.is_file():
        image_path = next((path.with_suffix(s) for s in IMAGE_SUFFIXES if path.with_suffix(s).exists()), image_path)
    extents = []
    for k, shape in enumerate(doc["shapes"]):
        if keep is not None and shape.get("label") not in keep:
            continue
        kind, points = shape.get("shape_type") or "polygon", shape.get("points") or []
        try:
            p = np.asarray(points, float).reshape(-1, 2)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: shape {k}: points are not [[x, y], ...]") from None
        if kind in ("rectangle", "polygon", "linestrip") and len(p) >= 2:
            extents.append(_points_extent(p))
        elif kind == "circle" and len(p) == 2:
            r = float(np.hypot(*(p[1] - p[0])))
            extents.append((p[0, 0] - r, p[0, 1] - r, p[0, 0] + r, p[0, 1] + r))
        elif kind == "ellipse" and len(p) >= 2:  # labelme's ellipse plug-ins: centre and a corner
            rx, ry = abs(p[1, 0] - p[0, 0]), abs(p[1, 1] - p[0, 1])
            extents.append(_ellipse_extent(p[0, 0], p[0, 1], rx, ry))
    return Labelled(image_path.name, _read_image(image_path), _boxes(extents))


# --- YOLO ---------------------------------------------------------------------------------------


def yolo_label_path(image: pathlib.Path) -> pathlib.Path:
    """Where an image's YOLO label file is: ``labels/<stem>.txt`` beside ``images/``, else beside the image."""
    if image.parent.name == "images":
        return image.parent.parent / "labels" / f"{image.stem}.txt"
    inside = image.parent / "labels" / f"{image.stem}.txt"
    return inside if inside.exists() else image.with_suffix(".txt")


def read_yolo_boxes(path: pathlib.Path, shape) -> np.ndarray:
    """(N, 4) boxes x, y, w, h px of a YOLO label file for an image of ``shape`` (H, W); none if absent or empty."""
    h, w = shape
    if not path.exists() or not path.read_text().strip():
        return np.zeros((0, 4))
    try:
        rows = np.loadtxt(path, ndmin=2)
    except ValueError:
        raise ValueError(f"{path}: not YOLO rows (class cx cy w h, normalised)") from None
    if rows.shape[1] < 5:
        raise ValueError(f"{path}: YOLO rows need 5 columns (class cx cy w h), found {rows.shape[1]}")
    cx, cy, bw, bh = rows[:, 1] * w, rows[:, 2] * h, rows[:, 3] * w, rows[:, 4] * h
    return _corner_boxes(cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2)


def _yolo(folder: pathlib.Path) -> list[Labelled]:
    root = folder / "images" if (folder / "images").is_dir() else folder
    images = sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not any(yolo_label_path(p).exists() for p in images):
        return []
    out = []
    for p in images:
        image = _read_image(p)
        out.append(Labelled(p.name, image, read_yolo_boxes(yolo_label_path(p), image.shape)))
    return out
