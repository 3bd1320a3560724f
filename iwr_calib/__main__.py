"""``python -m iwr_calib``: the command line."""

import sys

from iwr_calib.cli import main

sys.exit(main())
