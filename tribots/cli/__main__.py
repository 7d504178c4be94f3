"""``python -m tribots.cli``: the same as the ``tribots`` command."""

import sys

from tribots.cli import main

sys.exit(main())
