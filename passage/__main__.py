"""``python -m passage``."""

from passage.cli import entry

entry()
