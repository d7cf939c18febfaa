"""``python -m pipelines.tapered_channel``: the tapered channel end to end (see pipelines.run; ``--help`` for the options)."""

from .run import main

if __name__ == "__main__":
    raise SystemExit(main("tapered_channel"))
