"""lbtrack: lattice Boltzmann emulsions, and droplet tracks scored against the solver's exact droplets.

In a notebook::

    import lbtrack
    sim = lbtrack.simulate("simple", quick=True)   # frames + the solver's exact droplets
    tracks = lbtrack.track(sim)                     # pandas, trackpy's columns: frame, particle, x, y, ...
    lbtrack.score(tracks, sim)["MOTA"]
    tracks = lbtrack.track("experiment.tif", um_per_px=1.6, fps=2000)   # any TIFF stack, video, image folder

`track`, `detect`, `link`, `simulate`, `score`, `read_run` and
`to_napari_tracks` are the API (in ``lbtrack/api.py``); importing ``lbtrack`` loads none of torch,
OpenCV, Taichi or pandas until one of them is called.

The code lives in three packages with one-way imports (``lbm`` -> frames
file -> ``vision`` -> ``pipelines``); this one holds the API and the
``lbtrack`` command on top of them, and below them what all of them share:
the version, command-line parsing (``cli_parser``) and the machine's
resources (``resources``). ``docs/ARCHITECTURE.md`` is the map.
"""

from importlib.metadata import PackageNotFoundError, version

from . import api
from .api import FramesFile, RunFolder, detect, link, read_run, score, simulate, to_napari_tracks, track  # noqa: F401

try:
    __version__ = version("lbtrack")  # pyproject.toml is the one place the version is written
except PackageNotFoundError:  # a checkout that was never installed
    __version__ = "unknown"

__all__ = [*api.__all__, "__version__"]
