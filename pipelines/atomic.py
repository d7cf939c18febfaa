"""Result files replaced whole or not at all: written under a temporary name beside, then renamed.

A kill, a full disk or an error while a report, a metrics file or a track
table is written leaves the previous file (or none) in place, never half a
file: readers see the old content or the new, because ``os.replace`` within
one folder is atomic.
"""

from __future__ import annotations

import contextlib
import os
import pathlib


@contextlib.contextmanager
def replaced_atomically(*paths):
    """Yield temporary paths beside ``paths`` to write; rename them over ``paths`` when the block succeeds.

    If the block raises, the temporary files are removed and the targets
    are untouched.
    """
    targets = [pathlib.Path(p) for p in paths]
    temporaries = [t.with_name(f".{t.name}.partial") for t in targets]
    try:
        yield temporaries[0] if len(temporaries) == 1 else temporaries
        for tmp, target in zip(temporaries, targets):
            os.replace(tmp, target)
    finally:
        for tmp in temporaries:
            tmp.unlink(missing_ok=True)
