"""``python -m omip``: the same as the ``omip`` console script."""

import sys

from omip.cli import main

sys.exit(main())
