"""``python -m vision.evaluate``: AP@0.5 of the detector; the code is ``vision.detect.evaluate``."""

from .detect import evaluate as _command

if __name__ == "__main__":
    raise SystemExit(_command.main())
