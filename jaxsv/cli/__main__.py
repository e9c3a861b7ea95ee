"""``python -m jaxsv.cli``."""

import sys

from . import main

sys.exit(main())
