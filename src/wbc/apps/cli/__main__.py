"""``python -m wbc.apps.cli``."""

import sys

from wbc.apps.cli import main

sys.exit(main())
