"""Command-line entry point from a source checkout: ``python cli.py --help``.

Argument parsing lives in :mod:`pa10_tuning.cli`; the installed console script ``pa10-tune`` runs the
same ``main``.
"""

import sys

from pa10_tuning.cli import main

if __name__ == "__main__":
    sys.exit(main())
