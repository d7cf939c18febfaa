"""Camera overlays: the timestamp and metadata strips cameras burn into the top or bottom rows of a frame.

High-speed and microscope cameras write a strip of text (time, frame
number, model, frame rate) on a solid white or black band. Droplet-sized
glyphs ('0', 'o', '8') are round, so the band is found and left out before
droplets are looked for: from the frame's edge inwards, the rows where most
pixels sit at the ends of the grey scale (a solid band, or text on one),
with short gaps allowed between lines of text, and only where the picture
itself is not at the extremes (binarised frames). Scale bars (a lone strip) are
not round and need no rule of their own.
"""

from __future__ import annotations

import numpy as np

#: grey levels within this of 0 or 255 are a band's (a burnt-in overlay is drawn at the extremes)
SATURATED = 5
#: a row is the overlay's when this share of its pixels is saturated
BAND_SHARE = 0.45
#: rows of text or picture inside a band: a run of fewer non-band rows than this does not end it
GAP_ROWS = 4
#: overlay strips together take at most this share of the frame's rows
MAX_SHARE = 0.2
#: a band must be at least this many rows (one stray saturated row is not an overlay)
MIN_ROWS = 6


def _band(share: np.ndarray) -> int:
    """How many rows from the start of ``share`` (per-row saturated share) belong to an overlay band."""
    end, gap = 0, 0
    for k, v in enumerate(share):
        if v >= BAND_SHARE:
            end, gap = k + 1, 0
        else:
            gap += 1
            if gap >= GAP_ROWS:
                break
    return end if end >= MIN_ROWS else 0


def overlay_rows(grey: np.ndarray) -> tuple[int, int]:
    """(top, bottom): the numbers of rows at the top and the bottom of a grey uint8 frame that are overlay."""
    g = np.asarray(grey)
    share = ((g <= SATURATED) | (g >= 255 - SATURATED)).mean(axis=1)
    half = len(share) // 2
    top, bottom = _band(share[:half]), _band(share[::-1][:half])
    # a binarised or saturated picture is at the extremes everywhere: a band is one only against a picture
    # that is not, and only as a strip (MAX_SHARE of the rows)
    picture = share[top : len(share) - bottom]
    if top + bottom > MAX_SHARE * len(share) or not len(picture) or np.median(picture) >= BAND_SHARE:
        return 0, 0
    return top, bottom
