"""``python -m vision.finetune``: fine-tune the detector on labelled frames (``vision.detect.training.finetune``)."""

from .detect.training import finetune as _command

if __name__ == "__main__":
    raise SystemExit(_command.main())
