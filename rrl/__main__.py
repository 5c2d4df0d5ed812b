"""``python -m rrl``: the same as the ``rrl`` command."""

import sys

from rrl.cli import main

sys.exit(main())
