"""DeepSORT, vectorised over tracks, and what a tracked droplet is measured with.

kalman_filter.py      constant-velocity filter on (cx, cy, w/h, h), batched over tracks
nn_matching.py        appearance distance to each track's feature gallery
iou_matching.py       1 - IoU cost
linear_assignment.py  gating, min-cost matching, the matching cascade
track_state.py        one track: tentative -> confirmed -> deleted
tracker.py            Tracker.step(boxes, scores, features) -> tracks
centroid.py           a droplet's centroid measured in the image inside its box
mot_io.py             MOTChallenge text and trackpy-style CSV
"""
