"""Frame sources: a frames file, a folder of images, a TIFF stack, an image or a video, as grey uint8 (ny, nx) frames.

``open_source(path)`` picks the reader from what ``path`` is and raises
ValueError with one clear line when it cannot be read. Image folders are read
in natural order (``f2.png`` before ``f10.png``: the numbers in a name
compare as numbers), TIFF files as stacks of pages (multi-page TIFF, ImageJ
hyperstacks, OME-TIFF: ``tifffile``), 16-bit frames at the bit depth they
use (vision.conventions.as_grey).
"""

from __future__ import annotations

import itertools
import logging
import pathlib
import re
import sys

import numpy as np

from lbtrack.resources import check_memory
from vision.conventions import IMAGE_SUFFIXES, as_grey, stack_depth

#: frames of a long 16-bit recording read to find the white level they share
DEPTH_SAMPLE = 16
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v")


class FramesFileSource:
    """Frames of an HDF5 frames file (``/frames``, optionally ``/truth``)."""

    kind = "frames file"

    def __init__(self, path):
        from lbm.framefile import read_frames_file

        self.path = pathlib.Path(path)
        self.h5 = read_frames_file(self.path)
        self.frames = self.h5["frames"]
        if self.frames.shape[0] == 0:  # its shape is checked by read_frames_file
            self.h5.close()
            raise ValueError(f"{path}: /frames must be a non-empty (T, ny, nx) array")

    def __len__(self):
        return self.frames.shape[0]

    @property
    def shape(self):
        return tuple(self.frames.shape[1:])

    def __iter__(self):
        for k in range(0, len(self), 32):  # read in slabs: one HDF5 call per 32 frames
            yield from (as_grey(f) for f in self.frames[k : k + 32])

    def close(self):
        self.h5.close()


def is_solver_frames(source) -> bool:
    """Whether ``source`` is a frames file of the solver, whose grey levels are the phase fraction, rather than
    camera frames (images, stacks, videos; an array of frames): the test every stage reads its thresholds,
    rim growth and exposure matching from."""
    return getattr(source, "kind", None) == FramesFileSource.kind


def natural_key(name: str) -> tuple:
    """Sort key comparing the digit runs of a name as numbers: ``f2`` before ``f10``, ``img_9`` before ``img_10``."""
    return tuple((0, int(part), part) if part.isdigit() else (1, 0, part.lower()) for part in re.split(r"(\d+)", name))


def read_image(p) -> np.ndarray:
    """One image file as its array (the first page of a TIFF; 8 or 16 bits, grey or colour); ValueError naming it."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(p) as im:
            return np.asarray(im)
    except Image.DecompressionBombError:  # PIL refuses images over ~179 Mpx before decoding them
        raise ValueError(f"{p}: image too large to read (a decompression bomb or a mosaic)") from None
    except (UnidentifiedImageError, OSError):
        raise ValueError(f"{p}: not a readable image") from None


class ImageFolderSource:
    """Images of a folder in natural name order (``f2`` before ``f10``), all of one size; or one image file."""

    kind = "image folder"

    def __init__(self, path, files=None):
        self.path = pathlib.Path(path)
        if files is None:
            files = [
                p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
            ]
        else:  # one image: its messages name the file, not its folder
            self.kind = "image"
            if len(files) == 1:
                self.path = pathlib.Path(files[0])
        self.files = sorted(files, key=lambda p: natural_key(p.name))
        if not self.files:
            raise ValueError(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        sample = np.linspace(0, len(self.files) - 1, min(len(self.files), DEPTH_SAMPLE)).astype(int)
        first = read_image(self.files[0])
        self.depth = (
            stack_depth([first] + [read_image(self.files[k]) for k in sample[1:]]) if first.dtype == np.uint16 else None
        )
        self.shape = self._grey(self.files[0], first).shape

    def _grey(self, p, image) -> np.ndarray:
        try:
            return as_grey(image, self.depth)
        except ValueError as exc:
            raise ValueError(f"{p}: {exc}") from None

    def _read(self, p) -> np.ndarray:
        return self._grey(p, read_image(p))

    def __len__(self):
        return len(self.files)

    def __iter__(self):
        for p in self.files:
            img = self._read(p)
            if img.shape != self.shape:
                raise ValueError(f"{p}: size {img.shape} differs from the first image's {self.shape}")
            yield img

    def close(self):
        pass


class VideoSource:
    """Frames of a video file decoded with OpenCV."""

    kind = "video"

    def __init__(self, path):
        import cv2

        self.path = pathlib.Path(path)
        self.cap = cv2.VideoCapture(str(self.path))
        ok, first = self.cap.read() if self.cap.isOpened() else (False, None)
        if not ok:
            raise ValueError(f"{path}: video cannot be decoded")
        self.shape = first.shape[:2]
        self.n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT)) or 0
        self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        self._warned = False

    def __len__(self):
        return self.n

    def __iter__(self):
        import cv2

        self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        decoded = 0
        while True:
            ok, frame = self.cap.read()
            if not ok:
                break
            decoded += 1
            yield as_grey(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        if decoded < self.n and not self._warned:  # a truncated or damaged file: say so, once
            self._warned = True
            print(
                f"warning: {self.path}: the video declares {self.n} frames, {decoded} could be decoded "
                "(it ends early or is damaged); the results cover those",
                file=sys.stderr,
            )

    def close(self):
        self.cap.release()


class TiffStackSource:
    """The frames of a TIFF file: every page of a multi-page TIFF, the time series of an ImageJ or OME hyperstack.

    A plain stack (one page a frame) is read a page at a time, so a long
    high-speed recording need not fit in memory; a hyperstack's extra axes
    (Z, channels) are reduced to their first plane, and colour samples are
    averaged to grey, as for any frame (vision.conventions.as_grey).
    """

    kind = "TIFF stack"

    def __init__(self, path):
        import tifffile

        self.path = pathlib.Path(path)
        self.frames = None
        logging.getLogger("tifffile").setLevel(logging.CRITICAL)  # its warnings repeat what the error line says
        try:
            self.tif = tifffile.TiffFile(self.path)
            series = self.tif.series[0]
            axes, shape = series.axes, tuple(series.shape)
            if not axes.endswith(("YX", "YXS")):
                raise ValueError(f"axes {axes}: no image plane")
            plane = 2 if axes.endswith("YX") else 3
            if (
                len(axes) == plane + 1 and axes[0] in "TQIZ" and len(self.tif.pages) == shape[0]
            ):  # one page a frame: read lazily
                self.n, self.shape = shape[0], shape[1:3]
                sample = np.linspace(0, self.n - 1, min(self.n, DEPTH_SAMPLE)).astype(int)
                self.depth = stack_depth(self.tif.pages[int(k)].asarray() for k in sample)
            else:
                check_memory(int(np.prod(shape)) * series.dtype.itemsize, f"{path}'s TIFF series {shape}")
                self.frames = _time_series(series.asarray(), axes, shape, path)
                self.n, self.shape = len(self.frames), tuple(self.frames.shape[1:3])
                self.depth = stack_depth([self.frames.max(axis=0)]) if self.frames.dtype == np.uint16 else None
                self.tif.close()
        except (tifffile.TiffFileError, OSError, ValueError, IndexError, KeyError) as exc:
            why = f" ({exc})" if isinstance(exc, ValueError) and str(exc) else ""
            raise ValueError(f"{path}: not a readable TIFF stack{why}") from None

    def __len__(self):
        return self.n

    def __iter__(self):
        if self.frames is not None:
            yield from (as_grey(f, self.depth) for f in self.frames)
            return
        for k in range(self.n):
            try:
                page = self.tif.pages[k].asarray()
            except Exception as exc:  # tifffile raises many kinds on a damaged page
                raise ValueError(f"{self.path}: page {k} cannot be read ({exc})") from None
            yield as_grey(page, self.depth)

    def close(self):
        if self.frames is None:
            self.tif.close()


def _time_series(a: np.ndarray, axes: str, shape, path) -> np.ndarray:
    """(T, Y, X[, S]) from a TIFF series with tifffile's axes letters (T/Q/I/Z frames, S colour samples)."""
    frames_axis = next((ax for ax in "TQI" if ax in axes), "Z")  # Z is the sequence only where there is no time
    keep = tuple(slice(None) if ax in "YXS" or ax == frames_axis else 0 for ax in axes)
    a = a[keep]  # a hyperstack's channels and focal planes: the first of each
    kept = [ax for ax, k in zip(axes, keep) if isinstance(k, slice)]
    order = [kept.index(ax) for ax in (frames_axis, "Y", "X", "S") if ax in kept]
    a = np.transpose(a, order)  # planar colour (S before Y X) to the last axis
    if frames_axis not in kept:  # one image
        a = a[None]
    if a.ndim not in (3, 4) or not len(a) or (a.ndim == 4 and a.shape[3] not in (3, 4)):
        raise ValueError(f"{path}: TIFF of shape {tuple(shape)} (axes {axes}) is not a stack of 2D frames")
    return a


class ArraySource:
    """Frames held in memory: a (T, ny, nx) array or a list of (ny, nx) arrays (uint8, uint16 or float in [0, 1])."""

    kind = "frames in memory"

    def __init__(self, frames, name="frames"):
        if isinstance(frames, (list, tuple)):
            shapes = {np.shape(f) for f in frames}
            if len(shapes) > 1:
                raise ValueError(f"{name}: the frames differ in size ({', '.join(map(str, sorted(shapes)))})")
        self.frames = np.asarray(frames)
        if self.frames.ndim == 4 and self.frames.shape[3] in (3, 4):  # colour frames (T, ny, nx, 3|4)
            pass
        elif self.frames.ndim == 2:  # one frame
            self.frames = self.frames[None]
        if self.frames.ndim not in (3, 4) or not len(self.frames) or self.frames.dtype == object:
            raise ValueError(f"{name}: frames must be a non-empty (T, ny, nx) array or a list of (ny, nx) arrays")
        self.path = name
        self.depth = stack_depth([self.frames.max(axis=0)]) if self.frames.dtype == np.uint16 else None

    def __len__(self):
        return len(self.frames)

    @property
    def shape(self):
        return tuple(self.frames.shape[1:3])

    def __iter__(self):
        yield from (as_grey(f, self.depth) for f in self.frames)

    def close(self):
        pass


def probe_frames(source, n=4, within=100) -> list[np.ndarray]:
    """``n`` frames evenly spaced over the first ``within`` frames of a source (all of them if fewer)."""
    first = list(itertools.islice(iter(source), within))
    step = max(1, len(first) // n)
    return first[::step][:n]


def open_source(path):
    """A frame source for a frames file (.h5/.hdf5), a folder of images, a TIFF stack, one image or a video file."""
    p = pathlib.Path(path)
    if not p.exists():
        raise ValueError(f"{path}: no such file or folder")
    if p.is_dir():
        return ImageFolderSource(p)
    suffix = p.suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return VideoSource(p)
    if suffix in (".tif", ".tiff"):
        return TiffStackSource(p)
    if suffix in IMAGE_SUFFIXES:
        return ImageFolderSource(p.parent, files=[p])
    return FramesFileSource(p)
