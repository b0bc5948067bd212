"""``python -m proxreg``: the ``proxreg`` command line."""

import sys

from .cli import main

sys.exit(main())
