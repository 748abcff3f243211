"""``python -m comshift``."""

import sys

from comshift.cli import main

sys.exit(main())
