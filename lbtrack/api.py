"""The notebook API: frames in, pandas tables out, in trackpy's column names.

    import lbtrack
    sim = lbtrack.simulate("simple", quick=True)           # a frames file with the solver's exact droplets
    tracks = lbtrack.track(sim)                             # one row per droplet per frame
    lbtrack.score(tracks, sim)["MOTA"]
    tracks = lbtrack.track("my_video.avi", um_per_px=1.6, fps=2000)

Importing this module loads nothing heavy (no torch, OpenCV, Taichi or pandas): each function
imports what it needs when called. Errors are exceptions with one clear line (ValueError and
its subclasses; lbm.errors.ParameterError for solver parameters), never an exit of the
interpreter. The tables' columns are described in `pipelines.tables`.
"""

from __future__ import annotations

import json
import pathlib
import tempfile

from .cli_parser import checked, non_negative_int, positive_float, positive_int, probability

__all__ = [
    "FramesFile",
    "RunFolder",
    "detect",
    "link",
    "read_run",
    "score",
    "simulate",
    "to_napari_tracks",
    "track",
]

#: the scenarios `simulate` knows by name
SCENARIO_NAMES = ("simple", "tapered")


class FramesFile:
    """A frames file (HDF5) written by the solver: frames, exact droplets, events, parameters.

    Attributes
    ----------
    path : pathlib.Path
    frames : h5py.Dataset
        uint8 (T, ny, nx) grey frames, read lazily (``sim.frames[10]`` reads one frame).
    attrs : dict
        The file's attributes (scenario, parameters, steps per frame, software version), JSON decoded.

    The file stays open until `close` (or the end of a ``with`` block).
    """

    def __init__(self, path):
        from lbm.framefile import read_frames_file

        self.path = pathlib.Path(path)
        self._h5 = read_frames_file(self.path)
        self.frames = self._h5["frames"]

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def __repr__(self) -> str:
        n, ny, nx = self.frames.shape
        return f"FramesFile({str(self.path)!r}: {n} frames of {nx}x{ny}, scenario {self.attrs.get('scenario')!r})"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        self._h5.close()

    @property
    def attrs(self) -> dict:
        out = {}
        for key, value in self._h5.attrs.items():
            value = value.decode() if isinstance(value, bytes) else value
            if isinstance(value, str) and value[:1] in "{[":
                try:
                    value = json.loads(value)
                except ValueError:
                    pass
            out[key] = value.item() if hasattr(value, "item") and getattr(value, "ndim", 1) == 0 else value
        return out

    @property
    def solid(self):
        """bool (ny, nx): the walls (True on solid nodes)."""
        return self._h5["solid"][()]

    @property
    def truth(self):
        """The solver's droplets as a DataFrame: one row per droplet per frame (lbm.droplets.TRUTH_DTYPE's fields,
        px; ``particle`` = ``droplet_id``, ``x, y`` the mass-weighted centroid, ``box_x, box_y`` the box's corner)."""
        import pandas as pd

        from lbm.framefile import read_truth

        t = read_truth(self._h5)
        df = pd.DataFrame({name: t[name] for name in t.dtype.names})
        df = df.rename(columns={"x": "box_x", "y": "box_y"}).rename(columns={"cx": "x", "cy": "y"})
        df.insert(1, "particle", df["droplet_id"])
        return df

    @property
    def events(self):
        """Births, exits, break-ups and merges as a DataFrame (frame, kind, droplet_id, other_ids: list of ids).

        A break-up's ``droplet_id`` is the parent and ``other_ids`` its children; a merge's ``droplet_id``
        is the new droplet and ``other_ids`` the droplets that merged into it (lbm.identity).
        """
        import pandas as pd

        rows = self._h5["events"][()] if "events" in self._h5 else []
        return pd.DataFrame(
            {
                "frame": [int(r["frame"]) for r in rows],
                "kind": [r["kind"].decode() for r in rows],
                "droplet_id": [int(r["droplet_id"]) for r in rows],
                "other_ids": [[int(i) for i in r["other_ids"].decode().split(",") if i] for r in rows],
            },
            columns=["frame", "kind", "droplet_id", "other_ids"],
        )


def simulate(scenario="simple", *, out=None, frames=None, quick=False, seed=0, arch="cpu", progress=True, **parameters):
    """Simulate a channel with the lattice Boltzmann solver; return its `FramesFile`.

    Parameters
    ----------
    scenario : {"simple", "tapered"} or scenario object
        A named channel, or an ``lbm.scenarios.SimpleChannel`` / ``TaperedChannel`` of your own.
    out : str or pathlib.Path, optional
        Folder for ``frames.h5``; default a new temporary folder.
    frames : int, optional
        Number of frames (at least 2); default the scenario's.
    quick : bool
        The small, fast variant of a named scenario (seconds to a minute on a laptop).
    seed : int
        Seed of the initial packing jitter (>= 0).
    arch : str
        Taichi arch of the solver; "cpu" runs the native C kernel.
    progress : bool
        A progress bar.
    **parameters
        Scenario fields in lattice units (``u_inlet``, ``A``, ``A_h``, ``tau_dispersed``, ...), checked as
        the command line checks them.

    Returns
    -------
    FramesFile

    Raises
    ------
    ValueError or lbm.errors.ParameterError
        Naming the first bad parameter, before anything is written.
    """
    from lbm.scenarios import SCENARIOS
    from lbm.simulate import simulate as run_simulation

    if isinstance(scenario, str):
        if scenario not in SCENARIO_NAMES:
            raise ValueError(f"scenario {scenario!r}: expected one of {', '.join(SCENARIO_NAMES)} or a scenario object")
        cls = SCENARIOS[scenario]
        knobs = {"seed": checked("seed", seed, non_negative_int)} | _scenario_fields(cls, parameters)
        if frames is not None:
            knobs["frames"] = checked("frames", frames, positive_int)
            if knobs["frames"] < 2:
                raise ValueError("frames: must be at least 2")
        scenario = cls.quick(**knobs) if quick else cls(**knobs)
    elif parameters or frames is not None or quick:
        raise ValueError("a scenario object carries its own parameters: set them on it, not as keywords")
    scenario.params()  # refuse a scenario that cannot run before anything is written
    out = pathlib.Path(out) if out is not None else pathlib.Path(tempfile.mkdtemp(prefix="lbtrack-"))
    if (out / "frames.h5").exists():
        raise ValueError(f"{out}/frames.h5 exists: choose another out folder")
    summary = run_simulation(scenario, out, arch=arch, progress=progress)
    if summary["interrupted"]:
        raise KeyboardInterrupt
    return FramesFile(summary["path"])


def _scenario_fields(cls, parameters) -> dict:
    from pipelines.run import scenario_overrides

    try:
        return scenario_overrides(cls, [f"{k}={v}" for k, v in parameters.items()])
    except ValueError as exc:  # the command line's message, less its option's name
        raise ValueError(str(exc).removeprefix("--set ")) from None


def _positive(name, value):
    return None if value is None else checked(name, value, positive_float)


def _source(source):
    """A frame source (pipelines.sources) for whatever the user hands over."""
    import numpy as np

    from pipelines.sources import ArraySource, open_source

    if isinstance(source, FramesFile):
        return open_source(source.path)
    if isinstance(source, (str, pathlib.Path)):
        return open_source(source)
    if isinstance(source, (np.ndarray, list, tuple)):
        return ArraySource(source, name="frames")
    if hasattr(source, "__iter__") and hasattr(source, "shape") and hasattr(source, "close"):
        return source  # already a frame source
    raise ValueError(
        f"cannot read frames from a {type(source).__name__}: give a path (frames file, image folder, image, "
        "TIFF stack, video), a FramesFile, a (T, ny, nx) array or a list of (ny, nx) arrays"
    )


def _detect_keywords(droplet_size, look, weights, backend, conf, arch) -> dict:
    from pipelines.scaling import LOOK_CHOICES
    from vision.options import BACKENDS, DEFAULT_BACKEND, TORCH_ARCHES

    if look not in LOOK_CHOICES:
        raise ValueError(f"look {look!r}: expected one of {', '.join(LOOK_CHOICES)}")
    backend = DEFAULT_BACKEND if backend is None else backend
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if arch not in TORCH_ARCHES:
        raise ValueError(f"arch {arch!r}: expected one of {', '.join(TORCH_ARCHES)}")
    if weights is not None and not pathlib.Path(weights).is_file():
        raise ValueError(f"weights {weights}: no such file")
    return {
        "droplet_size": _positive("droplet_size", droplet_size),
        "look": look,
        "weights": None if weights is None else str(weights),
        "backend": backend,
        "conf": None if conf is None else checked("conf", conf, probability),
        "arch": arch,
    }


def track(
    source,
    *,
    droplet_size=None,
    um_per_px=None,
    fps=None,
    association="droplet",
    look="auto",
    embedder=True,
    weights=None,
    backend=None,
    conf=None,
    arch="auto",
    progress=True,
):
    """Detect and track the droplets of a recording: one row per droplet per frame.

    Parameters
    ----------
    source : str, pathlib.Path, FramesFile, numpy.ndarray or list of numpy.ndarray
        A path (frames file, folder of images, one image, TIFF stack, video), a `FramesFile`, a
        (T, ny, nx) array or a list of (ny, nx) arrays (uint8, uint16 or float in [0, 1]; colour is averaged).
    droplet_size : float, optional
        Typical droplet diameter in px; default estimated from the first frames.
    um_per_px : float, optional
        Image scale in µm per px; adds ``x_um, y_um, diameter_um, area_um2`` (and ``vx_um_s, vy_um_s`` with fps).
    fps : float, optional
        The recording's frame rate in frames per s; adds ``t_s``.
    association : {"droplet", "deepsort"}
        Droplet-aware association (the default) or DeepSORT as published.
    look : {"auto", "network", "segmentation"}
        The network or the classical segmentation, whichever the first frames support; or that one only.
    embedder : bool
        DeepSORT's appearance features; False tracks by motion only.
    weights : str or pathlib.Path, optional
        Detector weights of your own (.pt or Darknet .weights); default the shipped detectors.
    backend : {"onnxruntime-int8", "onnxruntime", "torch"}, optional
        The detector's backend; default onnxruntime-int8, the fastest on CPUs.
    conf : float
        The detector's confidence threshold, in (0, 1].
    arch : {"auto", "cpu", "cuda"}
        Where torch runs.
    progress : bool
        Progress bars.

    Returns
    -------
    pandas.DataFrame
        Columns as `pipelines.tables` describes (``frame, particle, x, y, size, mass, w, h, ...``),
        the same rows as ``python -m pipelines.track`` writes; ``df.attrs`` holds the look and scale
        chosen and the calibration.

    Raises
    ------
    pipelines.scaling.NothingDetectable (a ValueError)
        When neither the detector nor the segmentation finds droplets in the first frames.
    ValueError
        On unreadable input or a bad keyword, with one line saying which.
    """
    from pipelines.tables import tracks_table
    from pipelines.track import track_source

    um_per_px, fps = _positive("um_per_px", um_per_px), _positive("fps", fps)
    keywords = _detect_keywords(droplet_size, look, weights, backend, conf, arch)
    _association(association)
    src = _source(source)
    try:
        tracked = track_source(src, embedder=bool(embedder), association=association, progress=progress, **keywords)
        df = tracks_table(tracked.rows, src, tracked.settings["dark_droplets"], um_per_px=um_per_px, fps=fps)
    finally:
        src.close()
    df.attrs.update(_settings(tracked.settings))
    return df


def _association(association) -> None:
    from pipelines.tracking_stage import ASSOCIATIONS

    if association not in ASSOCIATIONS:
        raise ValueError(f"association {association!r}: expected one of {', '.join(ASSOCIATIONS)}")


def _settings(settings: dict) -> dict:
    return {k: v for k, v in settings.items() if isinstance(v, (str, int, float, bool, type(None)))}


def detect(
    frames,
    *,
    droplet_size=None,
    um_per_px=None,
    fps=None,
    look="auto",
    weights=None,
    backend=None,
    conf=None,
    arch="auto",
    progress=True,
):
    """Find the droplets of every frame (trackpy's ``batch``): one row per detection, no identities.

    Parameters are those of `track`.

    Returns
    -------
    pandas.DataFrame
        ``frame, x, y`` (box centres, px), ``size, mass, w, h, box_x, box_y, diameter, area, confidence``
        (`pipelines.tables`); `link` (or trackpy's ``tp.link``) turns it into tracks.
    """
    from pipelines.tables import detections_table
    from pipelines.track import detect_source

    um_per_px, fps = _positive("um_per_px", um_per_px), _positive("fps", fps)
    keywords = _detect_keywords(droplet_size, look, weights, backend, conf, arch)
    src = _source(frames)
    try:
        dets, settings, _ = detect_source(src, progress=progress, **keywords)
        df = detections_table(dets, src, settings["dark_droplets"], um_per_px=um_per_px, fps=fps)
    finally:
        src.close()
    df.attrs.update(_settings(settings))
    return df


def link(
    detections, frames=None, *, association="droplet", embedder=None, dark=None, um_per_px=None, fps=None, progress=True
):
    """Link detections into tracks with DeepSORT (trackpy's ``link``): the table `track` returns.

    Parameters
    ----------
    detections : pandas.DataFrame
        ``frame`` and boxes (``box_x, box_y, w, h``, or ``x, y`` centres with ``w, h``), px; or features of
        another tool (trackpy's ``x, y, size``: discs of diameter 2.83 ``size``).
    frames : optional
        The frames they were found in (anything `track` reads), for the droplets' measured centroids,
        appearance features and ``mass``; None tracks by motion only, with box centres as positions.
    association : {"droplet", "deepsort"}
    embedder : bool, optional
        Appearance features; default when frames are given.
    dark : bool, optional
        Droplets darker than their surroundings; default as `detect` found, else False.
    um_per_px, fps : float, optional
        As in `track`.
    progress : bool

    Returns
    -------
    pandas.DataFrame
        The table `track` returns.
    """
    from pipelines.size_distribution import reads_phase_fraction
    from pipelines.tables import boxes_of, tracks_table
    from pipelines.track import N_INIT
    from pipelines.tracking_stage import track_all

    um_per_px, fps = _positive("um_per_px", um_per_px), _positive("fps", fps)
    _association(association)
    dets = boxes_of(detections)
    if not dets:
        raise ValueError("no detections to link")
    dark = bool(detections.attrs.get("dark_droplets", False) if dark is None else dark)
    src = _source(frames) if frames is not None else None
    try:
        if src is not None and len(src) and len(src) < len(dets):
            raise ValueError(f"detections reach frame {len(dets) - 1} but the frames have {len(src)}")
        embed = None
        if src is not None and (embedder is None or embedder):
            from vision.embed.embedder import Embedder
            from vision.options import torch_device

            embed = Embedder(device=torch_device("auto"))
        elif embedder:
            raise ValueError("the appearance embedder needs the frames")
        # the solver's frames, read in its look, are measured by its rule; camera frames keep the detector's boxes
        phase = src is not None and reads_phase_fraction(detections.attrs, src)
        rows, _, _ = track_all(
            src,
            dets,
            embed,
            progress,
            dark=dark,
            association=association,
            n_init=min(N_INIT, len(dets)),
            phase_fraction=phase,
        )
        return tracks_table(rows, src, dark, um_per_px=um_per_px, fps=fps)
    finally:
        if src is not None:
            src.close()


def score(tracks, truth) -> dict:
    """The pipelines' tracking scores and physics checks of a tracks table against the solver's droplets.

    Parameters
    ----------
    tracks : pandas.DataFrame or RunFolder
        The table of `track` or `link`, or a run folder read back.
    truth : FramesFile, str or pathlib.Path
        The frames file the tracks were found in.

    Returns
    -------
    dict
        HOTA, DetA, AssA, MOTA, MOTP, IDF1, IDSW, ... (TrackEval's metric classes, IoU 0.5) and
        ``physics``: centroid and velocity errors (px, px / frame) and break-up outcomes.
    """
    from pipelines.ground_truth import read_truth
    from pipelines.run import validate
    from pipelines.tables import rows_of

    if isinstance(tracks, RunFolder):
        tracks = tracks.tracks
    own = not isinstance(truth, FramesFile)
    ff = FramesFile(truth) if own else truth
    try:
        table, events, _ = read_truth(ff._h5)
        out = validate(table, events, None, rows_of(tracks), len(ff))
    finally:
        if own:
            ff.close()
    out.pop("_errors", None)
    out.pop("ap50", None)
    return out


class RunFolder:
    """What a run left behind (``lbtrack run``, ``pipelines.track``), read back.

    Attributes
    ----------
    path : pathlib.Path
    tracks : pandas.DataFrame
        The tracks (`pipelines.tables`' columns), from tracks.txt and tracks.csv.
    detections : pandas.DataFrame or None
        detections.csv, where the run wrote one.
    metrics : dict or None
        metrics.json (scored pipeline runs) or track.json (``pipelines.track``).
    events : pandas.DataFrame or None
        Births, break-ups and merges found (events.csv: frame, kind, parents, children as lists of
        track ids, x, y px; a birth has no parents), where the run wrote them.
    """

    def __init__(self, path):
        import numpy as np

        from pipelines.tables import detections_table, tracks_table
        from vision.track.mot_io import read_mot

        self.path = pathlib.Path(path)
        if not self.path.is_dir():
            raise ValueError(f"{path}: not a run folder")
        mot, csv = self.path / "tracks.txt", self.path / "tracks.csv"
        if not mot.exists() or not csv.exists():
            raise ValueError(f"{path}: no tracks.txt and tracks.csv (not a finished run folder)")
        m = read_mot(mot)
        c = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2).reshape(-1, 8)
        if len(m) != len(c):
            raise ValueError(f"{path}: tracks.txt and tracks.csv disagree ({len(m)} and {len(c)} rows)")
        m = m[np.lexsort((m[:, 1], m[:, 0]))]
        rows = np.column_stack([m[:, 0] - 1, m[:, 1], m[:, 2:6], m[:, 6], c[:, 6:8]]) if len(m) else np.zeros((0, 9))
        from pipelines.metrics_schema import read_metrics

        info = self.path / "metrics.json"
        if info.exists():
            self.metrics = read_metrics(info)
        else:
            info = self.path / "track.json"
            self.metrics = json.loads(info.read_text()) if info.exists() else None
        calib = self.metrics or {}
        self.tracks = tracks_table(rows, um_per_px=calib.get("um_per_px"), fps=calib.get("fps"))
        self.events = None
        if (self.path / "events.csv").exists():
            import pandas as pd

            ev = pd.read_csv(self.path / "events.csv", dtype={"parents": str, "children": str})
            for side in ("parents", "children"):
                ev[side] = [[int(i) for i in str(v).split()] if v == v else [] for v in ev[side]]
            self.events = ev
        self.detections = None
        dets = self.path / "detections.csv"
        if dets.exists():
            d = np.loadtxt(dets, delimiter=",", skiprows=1, ndmin=2).reshape(-1, 6)
            n = int(d[:, 0].max()) + 1 if len(d) else 0
            self.detections = detections_table([d[d[:, 0] == k, 1:6] for k in range(n)])

    def __repr__(self) -> str:
        n = self.tracks["particle"].nunique()
        return f"RunFolder({str(self.path)!r}: {n} tracks over {self.tracks['frame'].nunique()} frames)"


def read_run(path) -> RunFolder:
    """Read a run folder back (`RunFolder`): tracks, detections, metrics."""
    return RunFolder(path)


def to_napari_tracks(tracks):
    """napari's tracks layer from a tracks table: ``viewer.add_tracks(data, graph=graph)``.

    Parameters
    ----------
    tracks : pandas.DataFrame
        With ``particle, frame, x, y`` (and ``parent`` where a lineage is known; 0 or NaN for none).

    Returns
    -------
    data : numpy.ndarray
        (N, 4) float rows ``[track_id, t, y, x]``, sorted by track then time (napari's order).
    graph : dict
        {child track id: [parent track ids]}; {} without a lineage.
    """
    import numpy as np

    missing = [c for c in ("particle", "frame", "x", "y") if c not in tracks]
    if missing:
        raise ValueError(f"tracks table lacks the column(s) {', '.join(missing)}")
    data = np.column_stack([np.asarray(tracks[c], float) for c in ("particle", "frame", "y", "x")]).reshape(-1, 4)
    data = data[np.lexsort((data[:, 1], data[:, 0]))]
    graph = {}
    if "parent" in tracks:
        for child, parent in zip(tracks["particle"], tracks["parent"]):
            if parent == parent and parent:  # not NaN, not 0
                graph.setdefault(int(child), [])
                if int(parent) not in graph[int(child)]:
                    graph[int(child)].append(int(parent))
    return data, graph
