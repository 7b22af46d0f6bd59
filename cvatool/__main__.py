"""``python -m cvatool``."""

from cvatool.cli._main import script

script()
