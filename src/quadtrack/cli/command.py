"""The ``quadtrack`` command line as a child process: this interpreter and this package, so a
campaign or ``run --via`` starts the same quadtrack that is running it (not whichever one is first
on ``PATH``)."""

from __future__ import annotations

import sys

#: argv prefix of a child ``quadtrack ...`` process
QUADTRACK_CLI: tuple[str, ...] = (sys.executable, "-m", "quadtrack.cli")
