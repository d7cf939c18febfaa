"""The API reference builds from the docstrings (pdoc, as ``make docs``) with no warning and no broken reference.

A reference is a name in single backticks in a public docstring (``track``,
``FramesFile``, ``pipelines.tables``); each must become a link in the page,
so a renamed function cannot leave a dead mention behind.
"""

import re
import warnings

import pytest

import lbtrack

#: what ``make docs`` documents (the Makefile's API_MODULES)
MODULES = ("lbtrack", "pipelines.tables")


def _references() -> set:
    """Names in single backticks in the public API's docstrings (double-backtick literals excluded)."""
    texts = [lbtrack.__doc__, lbtrack.api.__doc__] + [
        getattr(lbtrack, n).__doc__ or "" for n in lbtrack.__all__ if n != "__version__"
    ]
    texts += [m.__doc__ or "" for n in ("FramesFile", "RunFolder") for m in vars(getattr(lbtrack, n)).values()]
    return {m for t in texts for m in re.findall(r"(?<!`)`([A-Za-z_][\w.]*)`(?!`)", t)}


def test_the_api_reference_builds_without_warnings_or_broken_references(tmp_path):
    pdoc = pytest.importorskip("pdoc")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pdoc.render.configure(docformat="numpy", show_source=False)
        pdoc.pdoc(*MODULES, output_directory=tmp_path)
    page = (tmp_path / "lbtrack.html").read_text()
    linked = set(re.findall(r'<code><a href="[^"]*">([^<]+)</a></code>', page))
    refs = _references()
    assert {"track", "FramesFile", "pipelines.tables"} <= refs  # the check sees the references
    broken = sorted(r for r in refs if r.split(".")[-1] not in {x.split(".")[-1] for x in linked})
    assert broken == [], f"backticked names that are not links in the API reference: {broken}"
    for name in lbtrack.__all__:
        assert f'id="{name}"' in page or name == "__version__", f"{name} missing from the reference"
    assert (tmp_path / "pipelines" / "tables.html").exists()
