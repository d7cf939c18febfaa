"""``python -m vision.train_embedder``: train the appearance embedder; the code is ``vision.embed.train``."""

from .embed import train as _command

if __name__ == "__main__":
    raise SystemExit(_command.main())
