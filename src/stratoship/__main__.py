"""``python -m stratoship``."""

import sys

from stratoship.cli import main

sys.exit(main())
