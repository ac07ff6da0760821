"""``python -m stratoship``."""

from stratoship.cli import console

console()
