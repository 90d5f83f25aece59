"""``python -m torchfabrics.train ...``: see ``torchfabrics.train.cli``."""

from .cli import main

main()
