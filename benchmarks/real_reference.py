"""Reference boxes for the real development images, made by circle fitting checked by eye.

    python -m benchmarks.real_reference [--overlays DIR]

The real images in ``../shared/data/real/`` come without labels. Their
reference here is made by a method independent of lbtrack's detectors: the
Hough gradient transform of OpenCV (``HOUGH_GRADIENT_ALT``) with the radius
bands and the edge thresholds chosen for each image by looking at it
(``BANDS``), then looked at again on overlays (``--overlays``) and corrected
by hand where it missed or invented a droplet (``ADDED``, ``REMOVED``).
Each circle becomes the box of the droplet's outer rim (radius + ``RIM``).
The labels are written as YOLO rows (``class cx cy w h``, normalised) to
``benchmarks/real_labels/<set>/<image stem>.txt``, where ``benchmarks.real``
reads them. BENCHMARKS.md says how far to trust them.
"""
