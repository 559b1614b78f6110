"""``python -m perf``: the benchmark suite's command line (:mod:`perf.suite`)."""

import sys

from perf.suite import main

if __name__ == "__main__":
    sys.exit(main())
