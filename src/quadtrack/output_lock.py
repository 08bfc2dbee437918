"""One writer per output folder: an advisory lock beside ``--out`` for as long as a command writes it.

``run``, ``walk`` and ``sweep`` (and everything built on them) take the lock before they create
or touch ``--out``; a second command into the same folder while the first is running is refused
with one line that names the folder and the process holding it, instead of two runs whose files
end up interleaved (one trial's ``config.json`` from one sweep, its ``metrics.json`` from the
other) or one run silently replacing the other's folder.

The lock is ``fcntl.flock`` on a small file ``.NAME.lock`` in the folder's parent (not inside
the folder: a run's folder is replaced by a rename when it completes).  The kernel releases it
when the holder exits, however it exits (``kill -9`` included), so a crash never leaves a folder
locked; a lock file left by such a crash is taken over by the next command and removed when it
is done.  The file holds the holder's process id and command, for the message.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from quadtrack.errors import ConfigError


def lock_path(folder: Path) -> Path:
    """The lock file of output folder ``folder``: ``PARENT/.NAME.lock``."""
    folder = Path(folder).absolute()
    return folder.with_name(f".{folder.name}.lock")


class OutputLock:
    """``with OutputLock(out):`` — hold ``out``'s lock for the block, or raise :class:`ConfigError`
    at once (never wait) if another process holds it.  The folder's parent must exist."""

    def __init__(self, folder: Path, flag: str = "--out"):
        self.folder, self.flag = Path(folder), flag
        self.path = lock_path(self.folder)
        self._fd: int | None = None

    def __enter__(self) -> OutputLock:
        try:
            import fcntl
        except ImportError:  # no flock (Windows): the folder is not locked
            return self
        while self._fd is None:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise ConfigError(f"{self.flag} {self.folder}: cannot create its lock file {self.path} "
                                  f"({exc.strerror or exc}); allowed: a writable location") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 512).decode(errors="replace").strip() or "another process"
                os.close(fd)
                raise ConfigError(f"{self.flag} {self.folder} is in use by {holder}; allowed: another --out, "
                                  "or wait until that one ends") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:  # its last holder removed it between our open and our lock
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"process {os.getpid()} ({' '.join(['quadtrack', *sys.argv[1:]])[:300]})\n".encode())
            self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # while still holding it: a waiting opener sees the change
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None
