"""Reference boxes for the real development images, made by circle fitting checked by eye.

    python -m benchmarks.real_reference [--overlays DIR]

The real images in ``../shared/data/real/`` come without labels. Their
reference here is made by methods independent of lbtrack's detectors, with
the settings chosen for each image by looking at it (``BANDS``): the Hough
gradient transform of OpenCV (``HOUGH_GRADIENT_ALT``) with radius bands and
edge thresholds, or, where an image's droplets all look alike (a chain in a
channel, a packed monolayer), normalised cross-correlation with one of its
droplets cropped as the template (:func:`template_circles`). The result is
looked at again on overlays (``--overlays``) and corrected by hand where it
missed or invented a droplet (``ADDED``, ``REMOVED``). Each circle becomes
the box of the droplet's outer rim (radius + ``RIM``); an added droplet may
be an ellipse (cx, cy, half width, half height less ``RIM``).
The labels are written as YOLO rows (``class cx cy w h``, normalised) to
``benchmarks/real_labels/<set>/<image stem>.txt``, where ``benchmarks.real``
reads them. BENCHMARKS.md says how far to trust them.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

REAL = pathlib.Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"
LABELS = pathlib.Path(__file__).resolve().parent / "real_labels"
#: the outer rim beyond the Hough circle, which sits on the rim's steepest edge (px)
RIM = 2.0
#: a template match counts where the grey levels under it vary at least this share as much as the template's
MIN_CONTRAST = 0.5

#: image -> Hough passes (min radius, max radius, accumulator threshold param2, min centre distance), px
BANDS = {
    "microfluidic_scenes/snapshot_00.jpg": [(14, 26, 0.5, 20), (7, 13, 0.6, 10)],
    "microfluidic_scenes/droplets.png": [(7, 14, 0.6, 9)],
    "microfluidic_scenes/snapshot_10.jpg": [(12, 30, 0.6, 20), (3, 8, 0.7, 6)],
    "microfluidic_scenes/snapshot_58.jpg": [(4, 20, 0.6, 8)],
    "microfluidic_scenes/none.jpg": [(5, 60, 0.7, 10)],
    "microfluidic_scenes/snapshot_45.jpg": [(14, 26, 0.5, 20), (7, 13, 0.6, 10)],
    "microfluidic_scenes/snapshot_52.jpg": [(4, 12, 0.6, 7)],
    "microfluidic_scenes/snapshot_56.jpg": [(12, 30, 0.6, 20)],
    # droplets flowing through a taper, a junction's chain, packed monolayers (added 2026-12-25)
    "microfluidic_scenes/snapshot_1991.png": [("template", (541, 217, 26, 24), 0.62)],
    "microfluidic_scenes/snapshot_1992.png": [("template", (557, 217, 26, 24), 0.6)],
    "microfluidic_scenes/snapshot_22.jpg": [(30, 60, 0.6, 50), (10, 30, 0.5, 18)],
    "microfluidic_scenes/snapshot_04.jpg": [],
    "microfluidic_scenes/snapshot_34.jpg": [("template", (529, 385, 51, 51), 0.5)],
    "microfluidic_scenes/snapshot_37.jpg": [("template", (511, 314, 51, 51), 0.5)],
    "microfluidic_scenes/snapshot_35.jpg": [("template", (507, 381, 25, 25), 0.6)],
    "microfluidic_scenes/snapshot_53.jpg": [("template", (539, 371, 23, 23), 0.6)],
    "microfluidic_scenes/snapshot_59.jpg": [("template", (479, 359, 27, 27), 0.52)],
    "reinjected_droplet/20170616_Reinjection_at_00h02min0000000000.jpg": [(140, 190, 0.7, 100)],
    "reinjected_droplet/20170616_Reinjection_at_00h02min0000000006.jpg": [(140, 190, 0.7, 100)],
    "reinjected_droplet/20170616_Reinjection_at_00h02min0000000011.jpg": [(140, 190, 0.7, 100)],
}
#: image -> indices (in the order circles() returns them) of Hough circles that are no droplet
REMOVED: dict[str, list[int]] = {
    # the droplet still forming at the junction (1), the inner edge of a droplet (2, added whole below), the
    # bends of the serpentine channels (4-9) and an out-of-focus speck (10)
    "microfluidic_scenes/snapshot_10.jpg": [1, 2, 4, 5, 6, 7, 8, 9, 10],
    "microfluidic_scenes/snapshot_58.jpg": [20],  # a circle on the channel floor below the chain
    # the dispersed thread's tip at the junction (8), the serpentines' bends (2-7) and a speck (9)
    "microfluidic_scenes/snapshot_56.jpg": [2, 3, 4, 5, 6, 7, 8, 9],
    # template matches on a speck below the channel and the channel's floor under a droplet
    "microfluidic_scenes/snapshot_1991.png": [37],
    "microfluidic_scenes/snapshot_1992.png": [33, 38],
    # a circle too large for its droplet (3), the elongated droplets fitted as circles (1, 26, 30), added below
    "microfluidic_scenes/snapshot_22.jpg": [1, 3, 26, 30],
}
#: image -> droplets the circles missed, (cx, cy, r) px read off the overlay by eye
ADDED: dict[str, list[tuple[float, ...]]] = {
    # the droplet whose inner edge circle 2 was, and the two satellite droplets behind it
    "microfluidic_scenes/snapshot_10.jpg": [(635.0, 333.0, 27.0), (776.0, 309.0, 3.5), (882.0, 309.0, 3.5)],
    # two droplets in the clusters and one cut by the top edge
    "microfluidic_scenes/droplets.png": [(521.5, 29.0, 9.5), (484.5, 637.0, 12.5), (569.5, 5.5, 9.5)],
    "microfluidic_scenes/snapshot_58.jpg": [(55.0, 290.0, 10.0)],  # between circles 17 and 16
    "microfluidic_scenes/snapshot_56.jpg": [(1021.0, 283.0, 18.0)],  # cut by the right edge
    "microfluidic_scenes/snapshot_1991.png": [(636.0, 228.0, 11.0)],  # cut by the right edge
    # the two elongated droplets (ellipses), the one circle 3 overshot, a satellite at the top wall
    "microfluidic_scenes/snapshot_22.jpg": [
        (692.0, 309.0, 52.0, 39.0),
        (978.5, 321.5, 31.5, 16.5),
        (348.0, 251.0, 23.0),
        (422.0, 243.0, 8.0),
        (25.0, 200.0, 20.0),  # three at the left edge
        (8.0, 258.0, 19.0),
        (8.0, 365.0, 17.0),
    ],
    # the junction's chain (the droplet still on the thread's tip left out, as in snapshot_10) and a droplet
    # in the dispersed phase's channel
    "microfluidic_scenes/snapshot_04.jpg": [
        (543.0, 611.0, 9.0),
        (543.0, 651.0, 9.0),
        (543.0, 695.0, 9.0),
        (542.0, 737.0, 9.0),
        (565.0, 245.0, 7.0),
    ],
    # five droplets of the chain the circles skipped (two darker ones, three in the widening)
    "microfluidic_scenes/snapshot_52.jpg": [
        (518.0, 263.0, 9.0),
        (516.0, 490.0, 9.0),
        (517.0, 568.0, 9.0),
        (534.0, 727.0, 9.0),
        (535.0, 758.0, 9.0),
    ],
}


def template_circles(grey: np.ndarray, box, min_score: float) -> np.ndarray:
    """(N, 3) x, y, r of the places where ``grey`` matches the droplet in ``box`` (x, y, w, h px, one of its
    own): local maxima of the normalised cross-correlation over 0.7 of the box, at least ``min_score``, where
    the image under it has MIN_CONTRAST of the template's contrast. The
    image is mirrored out by half a box so that droplets the frame cuts match too; r = the box's mean half
    side less RIM, so that its reference box is the template's."""
    import cv2

    x, y, w, h = box
    template = grey[y : y + h, x : x + w]
    py, px = h // 2, w // 2
    padded = cv2.copyMakeBorder(grey, py, py, px, px, cv2.BORDER_REFLECT)
    score = cv2.matchTemplate(padded, template, cv2.TM_CCOEFF_NORMED)  # [i, j]: the window at (i, j) of padded
    reach = np.ones((int(0.7 * h) | 1, int(0.7 * w) | 1), np.uint8)
    # the correlation is blind to contrast: a faint patch of the background shaped like a droplet matches too
    window = padded.astype(np.float32)
    mean = cv2.boxFilter(window, -1, (w, h))
    spread = np.sqrt(np.maximum(cv2.boxFilter(window**2, -1, (w, h)) - mean**2, 0))
    spread = spread[h // 2 : h // 2 + score.shape[0], w // 2 : w // 2 + score.shape[1]]
    contrasted = spread >= MIN_CONTRAST * template.std()
    ys, xs = np.nonzero((score == cv2.dilate(score, reach)) & (score >= min_score) & contrasted)
    centre_x, centre_y = xs - px + (w - 1) / 2, ys - py + (h - 1) / 2
    return np.stack([centre_x, centre_y, np.full(len(xs), (w + h) / 4 - RIM)], 1).astype(float)


def circles(grey: np.ndarray, bands) -> np.ndarray:
    """(N, 3) x, y, r of the circles of all passes; a circle centred within 0.7 radii of an earlier one is dropped.

    A pass is a Hough band (min radius, max radius, param2, min centre distance) or a template
    ("template", (x, y, w, h), min score): :func:`template_circles`."""
    import cv2

    blurred = cv2.GaussianBlur(grey, (0, 0), 1.5)
    found: list[tuple[float, float, float]] = []
    for band in bands:
        if band[0] == "template":
            c = template_circles(grey, band[1], band[2])
        else:
            rmin, rmax, param2, spacing = band
            c = cv2.HoughCircles(
                blurred,
                cv2.HOUGH_GRADIENT_ALT,
                dp=1.5,
                minDist=spacing,
                param1=60,
                param2=param2,
                minRadius=rmin,
                maxRadius=rmax,
            )
            c = np.zeros((0, 3)) if c is None else c[0]
        for x, y, r in c:
            if all(np.hypot(x - a, y - b) > 0.7 * max(r, q) for a, b, q in found):
                found.append((float(x), float(y), float(r)))
    return np.array(found).reshape(-1, 3)


def reference(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(grey image, (N, 4) reference boxes x, y, w, h px) of one development image."""
    from PIL import Image

    grey = np.asarray(Image.open(REAL / name).convert("L"))
    found = circles(grey, BANDS[name])
    keep = np.setdiff1d(np.arange(len(found)), REMOVED.get(name, []))
    added = [(a[0], a[1], a[2], a[-1]) for a in ADDED.get(name, [])]  # circles' r as both half sides
    disc = np.concatenate([found[keep][:, [0, 1, 2, 2]], np.array(added, float).reshape(-1, 4)])
    rx, ry = disc[:, 2] + RIM, disc[:, 3] + RIM
    h, w = grey.shape
    x0, y0 = np.maximum(disc[:, 0] - rx, -0.5), np.maximum(disc[:, 1] - ry, -0.5)
    x1, y1 = np.minimum(disc[:, 0] + rx, w - 0.5), np.minimum(disc[:, 1] + ry, h - 0.5)
    return grey, np.stack([x0, y0, x1 - x0, y1 - y0], 1)


def write_labels(name: str, boxes: np.ndarray, shape) -> pathlib.Path:
    """YOLO rows ``0 cx cy w h`` (normalised) of ``boxes`` into real_labels/<set>/<stem>.txt."""
    h, w = shape
    out = LABELS / pathlib.Path(name).parent / (pathlib.Path(name).stem + ".txt")
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = [
        f"0 {(x + bw / 2 + 0.5) / w:.6f} {(y + bh / 2 + 0.5) / h:.6f} {bw / w:.6f} {bh / h:.6f}"
        for x, y, bw, bh in boxes
    ]
    out.write_text("".join(row + "\n" for row in rows))
    return out


def overlay(name: str, grey: np.ndarray, bands) -> np.ndarray:
    """The image with every Hough circle drawn and numbered (BGR), for checking by eye."""
    import cv2

    img = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    removed = set(REMOVED.get(name, []))
    for k, (x, y, r) in enumerate(circles(grey, bands)):
        colour = (0, 0, 255) if k in removed else (0, 200, 0)
        cv2.circle(img, (int(round(x)), int(round(y))), int(round(r)), colour, 1)
        cv2.putText(img, str(k), (int(x - r), int(y - r)), cv2.FONT_HERSHEY_SIMPLEX, 0.3, colour, 1)
    for x, y, *r in ADDED.get(name, []):
        axes = (int(round(r[0])), int(round(r[-1])))
        cv2.ellipse(img, (int(round(x)), int(round(y))), axes, 0, 0, 360, (255, 0, 0), 1)
    return img


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.real_reference", description=__doc__.split("\n\n")[0])
    p.add_argument("--overlays", type=pathlib.Path, help="also write each image's numbered circles here (PNG)")
    args = p.parse_args(argv)
    import cv2

    for name, bands in BANDS.items():
        grey, boxes = reference(name)
        path = write_labels(name, boxes, grey.shape)
        if args.overlays:
            args.overlays.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(args.overlays / (pathlib.Path(name).stem + ".png")), overlay(name, grey, bands))
        print(f"{name}: {len(boxes)} droplets -> {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
