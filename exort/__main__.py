"""``python -m exort`` runs the command line."""

import sys

from exort.cli import main

sys.exit(main())
