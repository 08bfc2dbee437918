"""The project's exception hierarchy.

Every message says what was wrong and what is allowed, so that a user can fix the input without
reading the source.
"""

from __future__ import annotations


class QuadtrackError(Exception):
    """Base class of every error raised on purpose by quadtrack."""


class ConfigError(QuadtrackError, ValueError):
    """A configuration value, scenario name or input file is malformed or out of range."""


class ModelError(QuadtrackError, ValueError):
    """A robot description makes no physical sense (negative mass, zero-length link, ...)."""


class FeatureError(QuadtrackError, ValueError):
    """Image features cannot be used: too few points, points behind the camera, NaN."""


class SolverError(QuadtrackError, RuntimeError):
    """An optimisation problem failed or was infeasible."""


def require(condition: bool, error: type[QuadtrackError], message: str) -> None:
    """Raise ``error(message)`` unless ``condition`` holds."""
    if not condition:
        raise error(message)
