"""``python -m panther_drake.cli``: the ``panther`` command."""

import sys

from panther_drake.cli import main

sys.exit(main())
