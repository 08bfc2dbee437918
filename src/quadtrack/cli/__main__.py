"""``python -m quadtrack.cli ...``: the same as the ``quadtrack`` command."""

import sys

from quadtrack.cli.main import main

sys.exit(main())
