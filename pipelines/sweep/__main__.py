"""``python -m pipelines.sweep``: see :mod:`pipelines.sweep.cli`."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
