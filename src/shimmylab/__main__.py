"""``python -m shimmylab``: the command line."""

from .cli import main

main()
