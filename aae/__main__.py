"""``python -m aae``: the ``aae`` command."""

from aae.cli import main

main()
