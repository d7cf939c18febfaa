"""``python -m pipelines.simple_channel``: the simple channel end to end (``pipelines.run``; ``--help``)."""

from .run import main

if __name__ == "__main__":
    raise SystemExit(main("simple_channel"))
