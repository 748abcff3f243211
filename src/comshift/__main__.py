"""``python -m comshift``."""

from comshift.cli import console

console()
