"""``python -m robosim``: the command line."""

import sys

from robosim.cli import main

sys.exit(main())
