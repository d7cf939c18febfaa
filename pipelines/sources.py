"""Frame sources: a frames file, a folder of images or a video, read as grey uint8 (ny, nx) frames.

``open_source(path)`` picks the reader from what ``path`` is and raises
ValueError with one clear line when it cannot be read.
"""

from __future__ import annotations

import itertools
import pathlib
import sys

import numpy as np

from vision.conventions import as_grey

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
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


class ImageFolderSource:
    """Images of a folder in name order (all of one size)."""

    kind = "image folder"

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise ValueError(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        self.shape = self._read(self.files[0]).shape

    def _read(self, p):
        from PIL import Image, UnidentifiedImageError

        try:
            return as_grey(np.asarray(Image.open(p)))
        except Image.DecompressionBombError:  # PIL refuses images over ~179 Mpx before decoding them
            raise ValueError(f"{p}: image too large to read (a decompression bomb or a mosaic)") from None
        except (UnidentifiedImageError, OSError):
            raise ValueError(f"{p}: not a readable image") from None
        except ValueError as exc:
            raise ValueError(f"{p}: {exc}") from None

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


class ArraySource:
    """Frames held in memory: a (T, ny, nx) uint8 array (robustness variants, tests)."""

    kind = "frames in memory"

    def __init__(self, frames, name="frames"):
        self.frames = np.asarray(frames)
        if self.frames.ndim != 3 or not len(self.frames):
            raise ValueError(f"{name}: frames must be a non-empty (T, ny, nx) array")
        self.path = name

    def __len__(self):
        return len(self.frames)

    @property
    def shape(self):
        return tuple(self.frames.shape[1:])

    def __iter__(self):
        yield from (as_grey(f) for f in self.frames)

    def close(self):
        pass


def probe_frames(source, n=4, within=100) -> list[np.ndarray]:
    """``n`` frames evenly spaced over the first ``within`` frames of a source (all of them if fewer)."""
    first = list(itertools.islice(iter(source), within))
    step = max(1, len(first) // n)
    return first[::step][:n]


def open_source(path):
    """A frame source for a frames file (.h5/.hdf5), a folder of images or a video file."""
    p = pathlib.Path(path)
    if not p.exists():
        raise ValueError(f"{path}: no such file or folder")
    if p.is_dir():
        return ImageFolderSource(p)
    if p.suffix.lower() in VIDEO_SUFFIXES:
        return VideoSource(p)
    if p.suffix.lower() in IMAGE_SUFFIXES:
        raise ValueError(f"{path}: a single image; give the folder that holds the sequence")
    return FramesFileSource(p)
