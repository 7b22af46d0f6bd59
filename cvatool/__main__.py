"""``python -m cvatool``."""

from cvatool.cli import main

main()
