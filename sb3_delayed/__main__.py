"""``python -m sb3_delayed``: the ``sb3-delayed`` command line."""

import sys

from sb3_delayed.cli import main

sys.exit(main())
