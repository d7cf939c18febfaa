"""``python -m vision.dataset``: write a synthetic Darknet dataset; the code is ``vision.detect.dataset``."""

from .detect import dataset as _command

if __name__ == "__main__":
    raise SystemExit(_command.main())
