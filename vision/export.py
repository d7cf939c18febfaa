"""``python -m vision.export``: export the detector (ONNX, Darknet); the code is ``vision.detect.export``."""

from .detect import export as _command

if __name__ == "__main__":
    raise SystemExit(_command.main())
