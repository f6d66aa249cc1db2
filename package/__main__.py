"""``python -m tissuebench``: the command line, as the ``tissuebench`` console script."""

from tissuebench.studies.cli import run

run()
