"""Atomic output folders: a run writes into a temporary folder beside ``--out`` and renames it to
``--out`` only once everything is written.

So a folder called ``--out`` is always a finished run (``metrics.json`` says whether it ran to the
end or was interrupted), never a crash's half-written remains; a failed run leaves nothing behind,
not even the parent folders it had to create.  A non-empty ``--out`` is refused unless
``overwrite`` is given, in which case the old folder is replaced only when the new run is complete:
a run interrupted (Ctrl-C) or failed half way leaves the old folder as it was.  While a run writes,
``--out`` is locked (:mod:`quadtrack.output_lock`): a second command into it is refused.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from quadtrack.errors import ConfigError
from quadtrack.output_lock import OutputLock


def check_output_dir(path: Path, overwrite: bool, flag: str = "--out") -> None:
    """Refuse ``path`` up front if it cannot become an output folder (before any work is done)."""
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise ConfigError(f"{flag} {path} exists and is not a folder; allowed: a new or empty folder")
        if not overwrite and any(path.iterdir()):
            raise ConfigError(f"{flag} {path} is not empty; allowed: a new or empty folder, or add --overwrite")
    _probe(path, flag)


def _probe(path: Path, flag: str, inside: bool = False) -> None:
    """Refuse ``path`` unless something can be created beside it (``inside``: in it): its nearest
    existing ancestor (``path`` itself) is a folder in which a folder can be made (and removed again)."""
    ancestor = path if inside else next(p for p in path.absolute().parents if p.exists() or p.is_symlink())
    if not ancestor.is_dir():
        raise ConfigError(f"{flag} {path}: {ancestor} is not a folder; allowed: a writable location")
    probe = ancestor / f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.probe"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot create a folder there ({exc.strerror or exc}); "
                          "allowed: a writable location") from None


def ensure_dir(path: Path, flag: str = "--out") -> None:
    """Create folder ``path`` (and its parents) for a command that writes into an existing folder
    (a sweep resumes in it); a file in the way, or a place where nothing can be created, is a
    :class:`ConfigError`."""
    if (path.exists() or path.is_symlink()) and not path.is_dir():
        raise ConfigError(f"{flag} {path} exists and is not a folder; allowed: a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {path}: cannot create a folder there ({exc.strerror or exc}); "
                          "allowed: a writable location") from None


def writable_dir(path: Path, flag: str = "--out") -> Path:
    """:func:`ensure_dir`, then refuse ``path`` (:class:`ConfigError`) unless files can be created
    in it (a read-only folder, a full disk's quota): checked before any work is done."""
    ensure_dir(path, flag)
    _probe(path, flag, inside=True)
    return path


@contextmanager
def locked_dir(path: Path, flag: str = "--out") -> Iterator[Path]:
    """``with locked_dir(out):`` — :func:`ensure_dir`, then hold ``out``'s lock for the block (a
    command that writes into an existing folder: a sweep, which resumes there).  A block that fails
    before writing anything (a setup error) leaves no folder it created."""
    new = not path.exists()
    ensure_dir(path, flag)
    try:
        with OutputLock(path, flag):
            yield path
    except BaseException:
        if new and path.is_dir() and not any(path.iterdir()):
            path.rmdir()
        raise


def check_output_file(path: Path, flag: str, suffix: str) -> None:
    """Refuse ``path`` up front unless it is a ``suffix`` file name in a location where a file can
    be created (probed by creating and removing a folder in its nearest existing ancestor)."""
    if path.suffix.lower() != suffix:
        raise ConfigError(f"{flag} {path}: allowed: a file name ending in {suffix}")
    if path.is_dir():
        raise ConfigError(f"{flag} {path} is a folder; allowed: a {suffix} file name")
    _probe(path, flag)


class AtomicOutputDir:
    """``with AtomicOutputDir(out, overwrite) as tmp:`` write into ``tmp``; on a normal exit
    ``tmp`` becomes ``out``, on an exception it is removed (and so are the parents it created).

    A caller whose run ended early sets :attr:`complete` to False before the block ends: then
    ``tmp`` becomes ``out`` only if ``out`` holds nothing (an interrupted run never replaces a
    complete one); otherwise it is removed and :attr:`kept_old` says so.  ``out`` is locked
    (:class:`~quadtrack.output_lock.OutputLock`) from before its first check to the rename."""

    def __init__(self, path: Path, overwrite: bool = False, flag: str = "--out"):
        self.path, self.overwrite, self.flag = Path(path), overwrite, flag
        self._created: list[Path] = []
        self.tmp: Path | None = None
        self._lock: OutputLock | None = None
        #: whether the run written into ``tmp`` ran to its end (see the class docstring)
        self.complete = True
        #: set on exit: an incomplete run was discarded and the old ``out`` kept
        self.kept_old = False

    def __enter__(self) -> Path:
        check_output_dir(self.path, self.overwrite, self.flag)
        parent = self.path.absolute().parent
        missing = [p for p in [parent, *parent.parents] if not p.exists()]
        try:
            for p in reversed(missing):
                p.mkdir()
                self._created.append(p)
        except OSError as exc:
            self._remove_created()
            raise ConfigError(f"{self.flag} {self.path}: cannot create a folder there "
                              f"({exc.strerror or exc}); allowed: a writable location") from None
        try:
            self._lock = OutputLock(self.path, self.flag).__enter__()
            check_output_dir(self.path, self.overwrite, self.flag)  # again: another run may have just ended
            # mkdir, not mkdtemp: the folder gets the user's usual permissions, not mkdtemp's 0700
            self.tmp = parent / f".{self.path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.partial"
            self.tmp.mkdir()
        except (OSError, ConfigError) as exc:
            self._unlock()
            self._remove_created()
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"{self.flag} {self.path}: cannot create a folder there "
                              f"({exc.strerror or exc}); allowed: a writable location") from None
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        try:
            if exc_type is not None or (not self.complete and _holds_files(self.path)):
                shutil.rmtree(self.tmp, ignore_errors=True)
                self.kept_old = exc_type is None
                if exc_type is not None:
                    self._unlock()
                    self._remove_created()
                if isinstance(exc, OSError) and str(exc.filename or "").startswith(str(self.tmp)):
                    # a full disk, a folder removed under the run: name the file as the user knows it
                    final = str(self.path) + str(exc.filename)[len(str(self.tmp)):]
                    kept = "left as it was" if self.path.exists() else "not created"
                    raise OSError(exc.errno, f"{exc.strerror or exc} (the run was not saved; {self.flag} "
                                  f"{self.path} {kept})", final) from None
                return
            old = None
            if self.path.exists():  # an empty folder, or one --overwrite replaces
                old = self.path.with_name(f".{self.path.name}.{self.tmp.name}.old")
                self.path.rename(old)
            self.tmp.rename(self.path)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        finally:
            self._unlock()

    def _unlock(self) -> None:
        if self._lock is not None:
            self._lock.__exit__(None, None, None)
            self._lock = None

    def _remove_created(self) -> None:
        for p in reversed(self._created):
            try:
                p.rmdir()
            except OSError:
                break
        self._created.clear()


def _holds_files(path: Path) -> bool:
    return path.is_dir() and any(path.iterdir())
