"""``python -m quadtrack.bench NAME ...``: the same as ``quadtrack bench NAME ...``."""

import sys

from quadtrack.cli.main import main

sys.exit(main(["bench", *sys.argv[1:]]))
