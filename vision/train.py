"""``python -m vision.train``: train the detector; the code is ``vision.detect.training.train``."""

from .detect.training import train as _command

if __name__ == "__main__":
    raise SystemExit(_command.main())
