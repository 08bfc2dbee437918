"""A run log streamed to disk: fixed-size chunks of rows appended to one raw file per channel, turned
into the usual ``log.npz`` and ``log.csv`` at the end without ever holding a whole channel.

So a run's memory does not grow with its length: the log keeps one chunk of rows in memory
(:data:`CHUNK_ROWS`, about a minute at 30 Hz), and writing the files reads the spool back a block
at a time.  The files are the same as an in-memory log's, byte for byte in ``log.csv`` and array
for array in ``log.npz``, so ``export``, the plots, a sweep's resume and every other reader are
unchanged; :class:`NpzChannels` reads the channels of a finished log on demand.

A spool file holds a channel's rows in C order as float64, ``(rows, *shape)``; the spool folder
lives inside the run's (temporary) output folder and is removed once the log is written, or with
that folder when the run fails.
"""

from __future__ import annotations

import shutil
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

#: Rows kept in memory before they are appended to the spool (2048 rows: 68 s at 30 Hz).
CHUNK_ROWS = 2048
#: Rows per block when the spool is read back into ``log.npz`` / ``log.csv``.
READ_ROWS = 4096
#: The bytes copied at a time into a ``log.npz`` member.
COPY_BYTES = 1 << 20


class Spool:
    """Per-channel raw files in ``folder``; :meth:`append` adds rows, :meth:`write_npz` and
    :meth:`write_csv` write the finished log."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.shapes: dict[str, tuple[int, ...]] = {}  # channel -> shape of one row
        self.rows = 0

    def _file(self, name: str) -> Path:
        return self.folder / f"{name}.f64"

    def append(self, chunk: Mapping[str, np.ndarray], n: int) -> None:
        """Append the first ``n`` rows of every channel of ``chunk`` (a channel seen for the first
        time after earlier chunks gets zero rows for those first)."""
        for name, arr in chunk.items():
            if name not in self.shapes:
                self.shapes[name] = arr.shape[1:]
                if self.rows:
                    with open(self._file(name), "wb") as f:
                        f.write(np.zeros((self.rows, *arr.shape[1:])).tobytes())
            with open(self._file(name), "ab") as f:
                f.write(np.ascontiguousarray(arr[:n], dtype=np.float64).tobytes())
        self.rows += n

    def blocks(self, name: str, rows: int = READ_ROWS) -> Iterator[np.ndarray]:
        """The channel's rows, ``rows`` at a time."""
        shape = self.shapes[name]
        width = int(np.prod(shape, dtype=int))
        with open(self._file(name), "rb") as f:
            for start in range(0, self.rows, rows):
                count = min(rows, self.rows - start)
                yield np.fromfile(f, dtype=np.float64, count=count * width).reshape(count, *shape)

    def write_npz(self, path: Path) -> None:
        """``path`` as ``np.savez_compressed`` writes it, from the spool, one block at a time."""
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
            for name, shape in self.shapes.items():
                with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                    header = {"descr": np.lib.format.dtype_to_descr(np.dtype(np.float64)),
                              "fortran_order": False, "shape": (self.rows, *shape)}
                    np.lib.format.write_array_header_1_0(member, header)
                    with open(self._file(name), "rb") as f:
                        while block := f.read(COPY_BYTES):
                            member.write(block)

    def write_csv(self, path: Path, header: str) -> None:
        """``path``: one line per row, every channel's columns side by side (``RunLog``'s layout)."""
        with open(path, "w") as out:
            out.write(header + "\n")
            streams = [self.blocks(name) for name in self.shapes]
            for parts in zip(*streams, strict=True):
                block = np.hstack([p.reshape(len(p), -1) for p in parts])
                np.savetxt(out, block, delimiter=",", fmt="%.6g")

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


class NpzChannels(Mapping):
    """The channels of a ``log.npz``, each read when first asked for and then kept: a finished
    log's reader (metrics, plots) loads only the channels it uses."""

    def __init__(self, path: Path):
        self.path = Path(path)
        with np.load(self.path, allow_pickle=False) as z:
            self._names = list(z.files)
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            if name not in self._names:
                raise KeyError(name)
            with np.load(self.path, allow_pickle=False) as z:
                self._cache[name] = z[name]
        return self._cache[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)
