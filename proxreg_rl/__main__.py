"""``python -m proxreg_rl`` runs the ``proxreg-rl`` command line."""

import sys

from proxreg_rl.cli import main

sys.exit(main())
