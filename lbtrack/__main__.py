"""``python -m lbtrack``: the ``lbtrack`` command."""

from .cli import main

raise SystemExit(main())
