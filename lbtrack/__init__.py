"""lbtrack: lattice Boltzmann emulsions, and droplet tracks scored against the solver's exact droplets.

The code lives in three packages with one-way imports (``lbm`` -> frames
file -> ``vision`` -> ``pipelines``); this one holds the ``lbtrack``
command, the version and what all of them share: command-line parsing
(``cli_parser``) and the machine's resources (``resources``).
``docs/ARCHITECTURE.md`` is the map.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("lbtrack")  # pyproject.toml is the one place the version is written
except PackageNotFoundError:  # a checkout that was never installed
    __version__ = "unknown"
