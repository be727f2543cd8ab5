"""``python -m gaitdash.cli``."""

import sys

from . import main

sys.exit(main())
