"""``python -m ftws``: the command line."""

import sys

from ftws.cli.main import main

sys.exit(main())
