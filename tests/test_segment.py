"""The classical second look (vision.detect.segment) on the looks cameras give, and how the pipelines choose it."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

REAL = pathlib.Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"


def _scores(found, truth):
    """(recall, precision) one to one at IoU >= 0.5."""
    from benchmarks.real import matches

    tp = matches(truth, found)
    return tp / max(1, len(truth)), (tp / len(found) if len(found) else float(not len(truth)))


# the bars are what the segmentation does today less a margin (BENCHMARKS.md has the measured rows), so
# that a change that loses droplets or gains hallucinations fails; where they are under the 0.90
# the comment says what is missed or invented
@pytest.mark.parametrize(
    "kind, recall, precision",
    [
        ("foam", 0.85, 0.95),  # 129 of 143: cells cut by the frame
        ("bubbles", 0.85, 0.95),  # bubbles cut by the frame whose bright spot opens onto it are missed
        ("binarised bubbles", 0.85, 0.95),
        ("particles", 1.0, 0.8),  # one bright patch of the mottle passes as a sixth particle
        ("packed droplets", 0.9, 0.9),
        ("channel droplets", 1.0, 0.9),
    ],
)
def test_each_camera_look_is_segmented(kind, recall, precision):
    """Rendered with exact boxes: the hypothesis chosen from the frame finds its droplets, cells or bubbles."""
    from benchmarks.real import rendered
    from vision.detect.segment_look import choose_hypothesis

    grey, truth = rendered(kind, 0)
    found = choose_hypothesis([grey]).detections[0]
    r, p = _scores(found, truth)
    assert r >= recall and p >= precision, (kind, r, p, len(found), len(truth))


@pytest.mark.parametrize("diameter, ring", [(12, 2), (20, 3), (45, 6)])
def test_a_particles_outline_is_its_refraction_rings_outer_edge(diameter, ring):
    """Brightfield particles, a bright core in a dark ring, on a mottled background: each particle's box spans
    the ring, not the core, and no light patch of the mottle is one.

    At 12 px the core is 8 px across: a box of the core alone has IoU 0.44 with the particle's, and its
    pixels alone score 0.55-0.9 as a shape, under the pipelines' trust in the segmentation (the particle's
    shape is its grown outline's). Seen as cells walled by the ring, a particle reaches half way into its
    own ring, not into the mottle's wider dark patches (once 27 px boxes for 20 px particles); the light
    patches have no ring.
    """
    from pipelines.scaling import SEGMENTATION_MEDIAN
    from vision.detect import optics
    from vision.detect.segment_look import choose_hypothesis

    for seed in range(3):
        grey, truth = optics.brightfield_particles(np.random.default_rng([5, seed]), (500, 500), diameter, ring=ring)
        found = choose_hypothesis([grey]).detections[0]
        assert _scores(found, truth) == (1.0, 1.0), (seed, found, truth)
        assert np.median(found[:, 4]) >= SEGMENTATION_MEDIAN, (seed, found[:, 4])
        centre = found[:, :2] + found[:, 2:4] / 2
        nearest = np.argmin(
            np.hypot(*(centre[None] - (truth[:, :2] + truth[:, 2:4] / 2)[:, None]).transpose(2, 0, 1)), 1
        )
        size = np.sqrt(found[nearest, 2] * found[nearest, 3])
        # the camera's blur widens a thin ring (12 px particles come out 14-15 px), and a blob's threshold lies
        # near the background's level (20 px ones outlined as dark blobs 22-24.5 px); the core alone fails
        assert np.all(np.abs(size - diameter) <= 0.2 * diameter + 1.0), (seed, size)


def test_texture_alone_is_not_taken_for_droplets():
    """A mottled background with dust: the network's confident boxes there are not trusted, nothing is found."""
    from benchmarks.real import rendered
    from pipelines.scaling import NothingDetectable, droplet_scale
    from pipelines.sources import ArraySource
    from vision.detect.detector import CAMERA_WEIGHTS, Detector

    grey, _ = rendered("texture", 1)
    with pytest.raises(NothingDetectable):
        droplet_scale(Detector(), ArraySource(grey[None]), camera=Detector(weights=CAMERA_WEIGHTS))


def test_an_empty_channel_with_a_dust_smudge_is_nothing_to_detect():
    """The real empty channel: the network, in one of its looks, boxes a defocused smudge of dust at 1.00,
    and the segmentation finds nothing; a box alone whose grey level ramps over more than a droplet's edge
    does is not trusted (its step is 1.1 times the in-focus limit, the real droplets' boxes 0.4-0.7)."""
    from PIL import Image

    from pipelines.scaling import NothingDetectable, droplet_scale
    from pipelines.sources import ArraySource
    from vision.conventions import as_grey
    from vision.detect.detector import CAMERA_WEIGHTS, Detector

    path = REAL / "microfluidic_scenes" / "none.jpg"
    if not path.exists():
        pytest.skip("no shared/data/real")
    grey = as_grey(np.asarray(Image.open(path).convert("RGB")))
    camera = Detector(weights=CAMERA_WEIGHTS, conf_threshold=0.5, rescue_threshold=0.25)
    with pytest.raises(NothingDetectable):
        droplet_scale(Detector(conf_threshold=0.5, rescue_threshold=0.25), ArraySource(grey[None]), camera=camera)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_plugs_between_droplets_in_a_channel_are_not_droplets(seed):
    """Rimmed droplets in a channel: the network also boxes the walled plugs of continuous phase between
    them; the segmentation's round droplets, all among the network's, are what is detected."""
    from pipelines.scaling import droplet_scale
    from pipelines.sources import ArraySource
    from vision.detect import optics
    from vision.detect.detector import CAMERA_WEIGHTS, Detector
    from vision.detect.scale import ScaledDetector

    grey, truth = optics.channel_droplets(np.random.default_rng(seed))[:2]
    det, scale = droplet_scale(Detector(), ArraySource(grey[None]), camera=Detector(weights=CAMERA_WEIGHTS))
    found = ScaledDetector(det, scale["scale"])([grey])[0]
    r, p = _scores(found, truth)
    assert r == 1.0 and p == 1.0, (scale["detector"], len(found), len(truth))


def test_unmatched_network_boxes_sized_unlike_droplets_are_gaps_and_like_them_missed_droplets():
    """pipelines.scaling.unmatched_size_ratio: the plugs between a chain's droplets and a packing's interstices
    are not droplet-sized; droplets the segmentation missed in a dense emulsion are."""
    from pipelines.scaling import unmatched_size_ratio

    chain = np.array([[x, 40, 30, 30, 0.9] for x in (10, 90, 170)])  # the segmentation's droplets
    plugs = np.array([[40, 42, 50, 26, 0.9], [120, 42, 50, 26, 0.9]])  # the walled gaps between them
    assert unmatched_size_ratio([np.concatenate([chain, plugs])], [chain]) == pytest.approx(np.sqrt(50 * 26) / 30)
    interstices = np.array([[40, 30, 10, 10, 0.9], [120, 60, 12, 12, 0.9]])
    assert unmatched_size_ratio([np.concatenate([chain, interstices])], [chain]) == pytest.approx(11 / 30)
    missed = np.array([[250, 40, 30, 30, 0.9], [10, 80, 31, 31, 0.9]])  # whole droplets next to the found ones
    assert unmatched_size_ratio([np.concatenate([chain, missed])], [chain]) == pytest.approx(30.5 / 30)
    assert unmatched_size_ratio([chain], [chain]) == 1.0  # nothing unmatched


def test_a_particle_video_gives_one_track_per_particle(tmp_path):
    """Five brightfield particles drifting over a mottled background: five tracks, none spurious beyond 5 frames."""
    import cv2

    from pipelines.track import main
    from vision.detect import optics

    rng = np.random.default_rng(3)
    background = optics.mottled_background(rng, (240, 320))
    start = np.array([[40.0, 50.0], [120.0, 60.0], [200.0, 120.0], [80.0, 170.0], [260.0, 190.0]])
    velocity = rng.uniform(-1.5, 1.5, (5, 2))
    frames = tmp_path / "frames"
    frames.mkdir()
    for t in range(24):
        img, _ = optics.brightfield_particles(rng, (240, 320), centres=start + t * velocity, background=background)
        cv2.imwrite(str(frames / f"{t:03d}.png"), img)
    out = tmp_path / "out"
    assert main([str(frames), "--out", str(out), "--no-video", "--no-progress", "--embedder", "off"]) == 0
    tracks = np.loadtxt(out / "tracks.txt", delimiter=",", ndmin=2)
    ids, lengths = np.unique(tracks[:, 1], return_counts=True)
    assert (lengths > 5).sum() == 5, lengths


def test_camera_text_strips_are_found_and_ignored():
    """A timestamp strip burnt into the bottom rows: found; its round glyphs are not droplets; binarised frames
    (at the grey scale's ends everywhere) have no strip."""
    import cv2

    from benchmarks.real import rendered
    from vision.detect.overlay import overlay_rows
    from vision.detect.segment import HYPOTHESES, segment

    grey, truth = rendered("bubbles", 0)
    framed = np.vstack([grey, np.full((30, grey.shape[1]), 255, np.uint8)])
    cv2.putText(framed, "00:04:30,484 0000000 563fps", (4, grey.shape[0] + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.4, 0, 1)
    assert overlay_rows(framed) == (0, 30)
    for hyp in HYPOTHESES:
        found = segment(framed, hyp)
        assert not np.any(found[:, 1] + found[:, 3] / 2 > grey.shape[0]), hyp.name
    binarised, _ = rendered("binarised bubbles", 0)
    assert overlay_rows(binarised) == (0, 0)


def test_contents_of_a_droplet_are_not_droplets():
    """A large rimmed droplet holding dark beads is one droplet (the beads are its contents)."""
    import cv2

    from vision.detect.segment_look import choose_hypothesis

    img = np.full((300, 300), 200, np.uint8)
    cv2.circle(img, (150, 150), 110, 60, 4, cv2.LINE_AA)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform(90, 210, (12, 2)):
        cv2.circle(img, (int(x), int(y)), 5, 70, -1, cv2.LINE_AA)
    found = choose_hypothesis([img]).detections[0]
    assert len(found) == 1 and abs(found[0, 2] - 224) < 8, found


def test_sixteen_bit_frames_are_read_at_their_sensor_depth():
    from vision.conventions import as_grey

    twelve_bit = np.array([[0, 2048, 4095]], np.uint16)
    assert as_grey(twelve_bit).tolist() == [[0, 128, 255]]
    assert as_grey(np.array([[0, 200]], np.uint16)).tolist() == [[0, 200]]  # an 8-bit picture in a 16-bit file
    assert as_grey(np.array([[0, 65535]], np.uint16)).tolist() == [[0, 255]]


@pytest.mark.skipif(not (REAL / "reinjected_droplet").is_dir(), reason="the real development images are not here")
def test_the_reinjected_droplet_is_one_droplet_in_every_frame():
    """Real high-speed frames: a droplet holding beads, a camera text strip: one droplet a frame, on its reference."""
    from PIL import Image

    from benchmarks.real import matches
    from benchmarks.real_reference import LABELS
    from pipelines.scaling import droplet_scale
    from pipelines.sources import ArraySource
    from vision.conventions import as_grey
    from vision.detect.detector import CAMERA_WEIGHTS, Detector
    from vision.detect.labelled import read_yolo_boxes
    from vision.detect.scale import ScaledDetector

    paths = sorted((REAL / "reinjected_droplet").glob("*.jpg"))
    frames = np.stack([as_grey(np.asarray(Image.open(p).convert("RGB"))) for p in paths])
    det, scale = droplet_scale(Detector(), ArraySource(frames[:2]), camera=Detector(weights=CAMERA_WEIGHTS))
    assert scale["detector"].startswith("segmentation")
    found = ScaledDetector(det, scale["scale"])(list(frames))
    assert [len(f) for f in found] == [1] * len(frames)
    for p, f in zip(paths, found):
        label = LABELS / "reinjected_droplet" / (p.stem + ".txt")
        if label.exists():
            assert matches(read_yolo_boxes(label, frames[0].shape), f) == 1


def test_the_opencv_morphology_is_scipys():
    """The segmentation's OpenCV stand-ins give scipy.ndimage's (and numpy's) results pixel for pixel."""
    from scipy import ndimage

    from vision.detect import segment

    rng = np.random.default_rng(8)
    for k in range(30):
        mask = ndimage.binary_opening(rng.random((37, 53)) > rng.uniform(0.2, 0.7))
        mask[:, : k % 4] = True  # touching the array's edge, where the border conventions differ
        assert (segment._filled(mask) == ndimage.binary_fill_holes(mask)).all()
        for n in (1, 2, 3, 8):
            assert (segment._dilated(mask, n) == ndimage.binary_dilation(mask, iterations=n)).all()
            assert (segment._eroded(mask, n) == ndimage.binary_erosion(mask, iterations=n)).all()
        assert np.allclose(segment._distance(mask), ndimage.distance_transform_edt(mask), atol=1e-5)
        values = rng.random(1 + k).astype(np.float32 if k % 2 else np.float64)
        assert segment._median(values) == float(np.median(values))


def test_a_bubble_whose_bright_centre_the_frame_cuts_is_found():
    """A binarised shadowgraph bubble (a dark disc round a bright centre) cut by the frame's edge through its
    centre: the centre is a bite the edge opens into its outline, not its outline, and is filled as an
    enclosed centre is (renders of binarised bubbles: recall 0.92 -> 1.00)."""
    from vision.detect.segment import HYPOTHESES, segment

    yy, xx = np.mgrid[:160, :200]
    frame = np.full((160, 200), 240, np.uint8)
    for cx, cy in ((40, 50), (100, 110), (194, 70)):  # the last one cut by the right edge through its centre
        r2 = (xx - cx) ** 2 + (yy - cy) ** 2
        frame[r2 <= 18**2] = 15
        frame[r2 <= 6**2] = 240
    dark = next(h for h in HYPOTHESES if h.dark and not h.cells and not h.faint)
    boxes = segment(frame, dark)
    cut = boxes[boxes[:, 0] + boxes[:, 2] > 199]
    assert len(boxes) == 3 and len(cut) == 1, boxes
    assert cut[0, 0] == pytest.approx(176 - 0.5, abs=1.5) and cut[0, 3] == pytest.approx(37, abs=2), cut


def test_an_object_the_frames_corner_cuts_is_scored_on_its_visible_outline():
    """A disc mostly in the frame at its corner scores as a disc cut at one side does; one cut at the
    frame's opposite sides (a strip across it) does not score."""
    from vision.detect.segment import _padded, shape_score

    yy, xx = np.mgrid[:40, :40]
    # each cropped to its box, as segment() scores a component: r 14 px, centre 10 px in from the cut sides
    corner = ((yy - 10) ** 2 + (xx - 10) ** 2 <= 14**2)[:25, :25]  # cut at the top and the left
    side = ((yy - 20) ** 2 + (xx - 10) ** 2 <= 14**2)[6:35, :25]  # cut at the left only
    assert shape_score(_padded(corner, 1), cut=(True, False, True, False))[0] > 0.5
    assert shape_score(_padded(side, 1), cut=(False, False, True, False))[0] > 0.5
    strip = np.zeros((40, 12), bool)
    strip[:, 2:10] = True
    assert shape_score(_padded(strip, 1), cut=(True, True, False, False))[0] == 0.0


@pytest.mark.parametrize("faint", [False, True])
def test_a_blobs_box_is_its_outline_where_the_step_is_half_done(faint):
    """Grey 30 px discs on white, blurred 1 px and noisy: boxed 30 px (31 pixels wide) by the strict and the
    faint dark-blob hypotheses, not out where the step's tail crosses the noise margin (that had boxed them
    33 px in the faint one, thresholded at the background's level less the margin)."""
    import cv2

    from vision.detect.segment import Hypothesis, segment

    rng = np.random.default_rng(3)
    img = np.full((200, 200), 230.0, np.float32)
    centres = [(50, 50), (140, 60), (60, 140), (145, 150)]
    for x, y in centres:
        cv2.circle(img, (x * 16, y * 16), 15 * 16, 150.0, -1, cv2.LINE_AA, 4)
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0, 3, img.shape)
    boxes = segment(np.clip(img, 0, 255).astype(np.uint8), Hypothesis(True, False, faint))
    assert len(boxes) == 4
    np.testing.assert_allclose(boxes[:, 2:4], 30.0, atol=1.0)


def test_droplets_shaded_from_one_side_are_cells_and_a_mottled_background_is_not():
    """Packed droplets lit from one side: each interior ramps in grey from one edge to the other, which is no
    texture; the wall test reads the interior's variation about the plane of its grey levels. A background
    mottled as much as those interiors vary, with no rims, still gives nothing."""
    import cv2

    from vision.detect.segment import HYPOTHESES, segment

    cells = HYPOTHESES[4]
    assert cells.name == "segmentation, cells walled by dark lines"
    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[:240, :320]
    centres = [(40 + 60 * i + 30 * (j % 2), 40 + 52 * j) for j in range(4) for i in range(5)]
    img = np.full((240, 320), 150.0)
    for cx, cy in centres:
        inside = np.hypot(xx - cx, yy - cy) < 25
        img[inside] = 120 + 1.6 * (yy - cy)[inside]  # +-40 grey levels from the lit side to the other
    img = np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)
    for cx, cy in centres:
        cv2.circle(img, (cx, cy), 26, 40, 3, cv2.LINE_AA)
    assert len(segment(img, cells)) >= 19
    mottle = cv2.GaussianBlur(rng.normal(0, 1, (240, 320)), (0, 0), 4)
    mottle = np.clip(150 + 12 * mottle / mottle.std() + rng.normal(0, 2, mottle.shape), 0, 255).astype(np.uint8)
    assert len(segment(mottle, cells)) == 0


def test_a_large_cells_closing_averaged_down_is_the_exact_closing_to_a_pixel_or_two():
    """Above MAX_EXACT_CLOSING_PX the closing runs on the mask averaged down: on a field 240 px across with
    notches and a slot, it fills what the exact closing fills, and differs from it only along the outline."""
    import cv2

    from vision.detect.segment import MAX_EXACT_CLOSING_PX, _closed, _padded

    yy, xx = np.mgrid[:300, :300]
    comp = np.hypot(xx - 150, yy - 150) < 120
    comp &= ~((abs(xx - 150) < 3) & (yy < 150))  # a slot 5 px wide to the centre
    for k in range(6):  # notches round the rim
        a = k * np.pi / 3
        comp &= np.hypot(xx - 150 - 115 * np.cos(a), yy - 150 - 115 * np.sin(a)) > 12
    r = 24
    assert r > MAX_EXACT_CLOSING_PX
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    exact = cv2.morphologyEx(_padded(comp, r + 1, np.uint8), cv2.MORPH_CLOSE, disk)[r + 1 : -r - 1, r + 1 : -r - 1]
    exact = exact.astype(bool) | comp
    coarse = _closed(comp, r)
    assert (coarse >= comp).all()
    slot = (abs(xx - 150) < 3) & (yy < 150) & (yy > 60)
    assert coarse[slot].all() and exact[slot].all()  # the slot, far narrower than the disc, is filled
    # elsewhere the two part only along the outline, within 2 px of the exact closing's edge
    edge = exact ^ cv2.erode(exact.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    near = cv2.dilate(edge.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert not ((exact ^ coarse) & ~near).any()
