"""``python -m pipelines.tapered_channel``: the tapered channel end to end (``pipelines.run``; ``--help``)."""

from .run import main

if __name__ == "__main__":
    raise SystemExit(main("tapered_channel"))
