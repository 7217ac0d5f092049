"""``python -m stewart_dyn.tuning``: the same as ``stewart-dyn tune``."""

import sys

import matplotlib

from .command import main

matplotlib.use("Agg")
sys.exit(main())
