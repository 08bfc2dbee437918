"""User input: reading data files safely, one-line messages from pydantic, command-line value types.

Everything a user hands to quadtrack (a target file, a config file, a command-line value) passes
through here before it reaches the code that uses it, and every refusal is a :class:`ConfigError`
whose one-line message names the field (``config.sim.noise.pixel``, ``--duration``) and says what
is allowed.

Files are read as UTF-8 text of bounded size, parsed as JSON or YAML (by suffix), and the parsed
tree is checked to be plain data — mappings with string keys, lists, strings, numbers, booleans,
null — of bounded depth and size before anyone walks it, so a binary file, a 100 000-deep
nesting or a YAML alias bomb is refused rather than crashing the parser or its user.

Typed validation of the parsed data is pydantic's, in strict mode (no ``"3"`` for 3, no ``true``
for 1.0, no NaN or infinity, no unknown keys) over the project's own dataclasses:
:func:`format_validation_error` turns its report into one line.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from quadtrack.errors import ConfigError

#: Largest input file read (bytes): a long waypoint list fits many times over.
MAX_FILE_BYTES = 16 * 1024 * 1024
#: Deepest nesting of mappings and lists in an input (a config needs 6 levels, a target 3).
MAX_DEPTH = 32
#: Most values (mappings, lists, scalars) in one input, counting shared YAML aliases each time.
MAX_VALUES = 1_000_000
#: Largest integer in an input file (larger ones overflow a float).
MAX_INT = 2**63
#: Largest seed: the generators and MuJoCo take 32-bit unsigned seeds.
MAX_SEED = 2**32 - 1


def read_data_file(path: str | Path, what: str) -> Any:
    """Parse a ``.json`` or ``.yaml``/``.yml`` file (any other suffix: YAML, a superset of JSON).

    ``what`` names the file in messages ("target file", "config").  The result is plain data
    (see :func:`check_plain_data`)."""
    import yaml

    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"{what} {path} is larger than {MAX_FILE_BYTES // 2**20} MiB; allowed: a smaller text file")
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark, as some editors write, is no error
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {path} is not UTF-8 text (a binary file?); allowed: a JSON or YAML file") from None
    if "\x00" in text:
        raise ConfigError(f"{what} {path} contains NUL bytes (a binary file?); allowed: a JSON or YAML file")
    kind = "JSON" if path.suffix.lower() == ".json" else "YAML"
    try:
        data = json.loads(text) if kind == "JSON" else yaml.safe_load(text)
    except RecursionError:
        raise ConfigError(f"{what} {path} is nested too deeply; allowed: at most {MAX_DEPTH} levels") from None
    except (ValueError, yaml.YAMLError) as exc:  # json.JSONDecodeError is a ValueError
        detail = " ".join(str(exc).split())
        raise ConfigError(f"{what} {path} is not valid {kind}: {detail}") from None
    check_plain_data(data, f"{what} {path}")
    return data


def _load_npz(path: str | Path) -> tuple[dict, str | None]:
    """``(arrays, None)``, or ``({}, what went wrong)`` for a file that is not a whole ``.npz``: every
    array is read in full (so a damaged member's CRC shows), never a pickle."""
    import zipfile
    import zlib

    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            return {name: z[name] for name in z.files}, None
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        detail = exc.strerror if isinstance(exc, OSError) and exc.strerror else " ".join(str(exc).split())[:120]
        return {}, f"{type(exc).__name__}: {detail}"


def npz_problem(path: str | Path) -> str | None:
    """Why ``path`` is not a whole ``.npz`` ("BadZipFile: File is not a zip file"), or None."""
    return _load_npz(path)[1]


def read_npz(path: str | Path, what: str) -> dict:
    """Every array of a ``.npz`` file; a missing, truncated or corrupt file is a
    :class:`ConfigError` naming ``what`` ("log", "NaN dump") and the file."""
    arrays, problem = _load_npz(path)
    if problem is not None:
        raise ConfigError(f"{what} {path} is damaged or not a .npz file ({problem}); "
                          "allowed: a whole .npz written by quadtrack")
    return arrays


def check_plain_data(data: Any, where: str, max_magnitude: float | None = None) -> None:
    """Refuse anything but JSON-like data of at most :data:`MAX_DEPTH` levels and
    :data:`MAX_VALUES` values (iteratively: a deep input cannot exhaust the stack here), and, with
    ``max_magnitude``, finite floats larger than it in size."""
    stack: list[tuple[Any, int, str]] = [(data, 1, "")]
    count = 0
    while stack:
        value, depth, at = stack.pop()
        count += 1
        if count > MAX_VALUES:
            raise ConfigError(f"{where} holds more than {MAX_VALUES} values (a YAML alias bomb?); "
                              "allowed: a plain motion or config")
        if depth > MAX_DEPTH:
            raise ConfigError(f"{where} is nested more than {MAX_DEPTH} levels deep at {at or 'the top'}; "
                              f"allowed: at most {MAX_DEPTH}")
        if isinstance(value, dict):
            for key, item in value.items():
                if not isinstance(key, str):
                    raise ConfigError(f"{where}: key {key!r} at {at or 'the top'} is not a string; "
                                      "allowed: string keys")
                stack.append((item, depth + 1, f"{at}.{key}" if at else key))
        elif isinstance(value, list):
            stack.extend((item, depth + 1, f"{at}[{i}]") for i, item in enumerate(value))
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT:
            raise ConfigError(f"{where}: {at or 'the top'} is an integer of {len(str(abs(value)))} digits; "
                              f"allowed: integers of magnitude up to 2^63")
        elif (max_magnitude is not None and isinstance(value, float) and math.isfinite(value)
              and abs(value) > max_magnitude):  # (integers: seeds, pixel counts have their own bounds)
            raise ConfigError(f"{where}{'.' + at if at else ''}: {value:g} is too large; allowed: numbers of "
                              f"magnitude up to {max_magnitude:g} (SI units)")
        elif value is not None and not isinstance(value, bool | int | float | str):
            raise ConfigError(f"{where}: {at or 'the top'} is a {type(value).__name__}; allowed: mappings, lists, "
                              "strings, numbers, booleans, null")


def location(loc: tuple[Any, ...], root: str) -> str:
    """``('sim', 'noise', 'pixel')`` -> ``root.sim.noise.pixel``; list indices as ``[i]``."""
    text = root
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def field_names(root: Any, loc: tuple[Any, ...]) -> list[str] | None:
    """The field names of the dataclass or pydantic model at ``loc`` below type ``root`` (None if
    ``loc`` does not lead to one): what an unknown key could have been."""
    import dataclasses
    import typing

    def record(tp: Any) -> Any:
        """``tp`` itself, or the one record type inside an optional or a container."""
        if dataclasses.is_dataclass(tp) or hasattr(tp, "model_fields"):
            return tp
        for arg in typing.get_args(tp):
            found = record(arg)
            if found is not None:
                return found
        return None

    tp = record(root)
    for part in loc:
        if tp is None:
            return None
        if isinstance(part, int):
            continue
        hints = typing.get_type_hints(tp)
        if part not in hints:
            return None
        tp = record(hints[part])
    if tp is None:
        return None
    return [f.name for f in dataclasses.fields(tp)] if dataclasses.is_dataclass(tp) else list(tp.model_fields)


def format_validation_error(exc: Any, root: str, root_type: Any = None) -> str:
    """One line from a pydantic ``ValidationError``: the first problem's field, what is wrong and
    the value given, and how many more there are.  With ``root_type`` (the validated type), an
    unknown key is answered with the allowed ones."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    message = first["msg"].removeprefix("Value error, ")
    loc = tuple(first["loc"])
    if first["type"] in ("unexpected_keyword_argument", "extra_forbidden"):
        allowed = field_names(root_type, loc[:-1]) if root_type is not None else None
        message = "unknown field" + (f"; allowed: {', '.join(allowed)}" if allowed else "")
        return location(loc, root) + ": " + message + _more(errors)
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):  # a tuple too short
        loc, message = loc[:-1], f"too few items (no item [{loc[-1]}])"
    where = location(loc, root)
    text = f"{where}: {message}"
    if first["type"] not in ("value_error", "missing", "assertion_error") and "input" in first:
        given = repr(first["input"])
        text += f", got {given if len(given) <= 60 else given[:57] + '...'}"
    return text + _more(errors)


def _more(errors: list) -> str:
    return f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""


# -- command-line value types (argparse ``type=``): a bad value is argparse's one-line error -----------

def finite_float(text: str) -> float:
    """A finite number (no ``nan``/``inf``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; give a finite number")
    return value + 0.0  # -0.0 is 0.0 (it passes ">= 0" yet flips the sign of what it scales)


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative; allowed: a finite number >= 0")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; give a finite number > 0")
    return value


def probability(text: str) -> float:
    """A number in [0, 1)."""
    value = finite_float(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; give a probability in [0, 1)")
    return value


def seed(text: str) -> int:
    """An integer seed in [0, 2^32 - 1]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; allowed: 0 to {MAX_SEED}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text} is out of range; allowed: 0 to {MAX_SEED}")
    return value


def bounded_int(low: int, high: int):
    """An argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer; allowed: {low} to {high}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text} is out of range; allowed: {low} to {high}")
        return value

    parse.__name__ = f"integer in [{low}, {high}]"
    return parse
