"""``python -m robosim``: the command line."""

import sys

try:
    from robosim.cli import main
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing was written yet
    print("robosim: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
