"""video.mp4: frames with boxes, ids and short trailing trajectories (H.264, plays in browsers).

Encoded by the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships (libx264,
yuv420p), drawn with OpenCV.
"""

from __future__ import annotations

import collections

import numpy as np
from tqdm import tqdm


def _bgr(track_id: int):
    from .figures import id_colour

    r, g, b = id_colour(track_id)
    return int(b * 255), int(g * 255), int(r * 255)


def write_video(path, source, tracks, fps=20, trail=15, progress=True):
    """Write ``path`` from the frames of ``source`` and track rows (frame, id, x, y, w, h, ...)."""
    import cv2
    import imageio_ffmpeg

    h, w = source.shape
    H, W = h + h % 2, w + w % 2  # yuv420p needs even sizes
    by_frame = collections.defaultdict(list)
    for r in tracks:
        by_frame[int(r[0])].append(r)
    history = collections.defaultdict(lambda: collections.deque(maxlen=trail))
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (W, H),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=2,
        quality=7,
        output_params=["-movflags", "+faststart"],
    )
    writer.send(None)
    try:
        for k, frame in enumerate(
            tqdm(source, total=len(source), desc="video", unit="frame", disable=not progress, mininterval=1.0)
        ):
            img = cv2.cvtColor(np.pad(frame, ((0, H - h), (0, W - w)), mode="edge"), cv2.COLOR_GRAY2BGR)
            for r in by_frame.get(k, []):
                tid, (x, y, bw, bh) = int(r[1]), r[2:6]
                c = _bgr(tid)
                trail_pts = history[tid]
                trail_pts.append((round(x + bw / 2), round(y + bh / 2)))
                if len(trail_pts) > 1:
                    cv2.polylines(img, [np.array(trail_pts, np.int32)], False, c, 1, cv2.LINE_AA)
                cv2.rectangle(img, (int(x), int(y)), (int(x + bw), int(y + bh)), c, 1)
                cv2.putText(
                    img, str(tid), (int(x), max(int(y) - 2, 8)), cv2.FONT_HERSHEY_SIMPLEX, 0.3, c, 1, cv2.LINE_AA
                )
            cv2.putText(img, f"frame {k}", (4, H - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
            writer.send(np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB)))
    finally:
        writer.close()
    return path
