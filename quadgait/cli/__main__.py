"""``python -m quadgait.cli``: the command line (:func:`quadgait.cli.main`)."""

from quadgait.cli import main

main()
