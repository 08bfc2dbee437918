"""Checks of a description's physical quantities at construction: one-line ``ModelError`` messages
naming the quantity, the value found and what is allowed."""

from __future__ import annotations

import math

from quadtrack.errors import ModelError, require


def require_positive(name: str, value: float, unit: str) -> None:
    require(math.isfinite(value) and value > 0.0, ModelError, f"{name} must be a finite number > 0 {unit}, "
            f"got {value}")


def require_nonnegative(name: str, value: float, unit: str) -> None:
    require(math.isfinite(value) and value >= 0.0, ModelError, f"{name} must be a finite number >= 0 {unit}, "
            f"got {value}")


def require_inertia(name: str, inertia: tuple[float, float, float]) -> None:
    require(len(inertia) == 3, ModelError, f"{name} must be 3 principal moments (kg m^2), got {inertia}")
    for v in inertia:
        require_positive(name, v, "kg m^2")
    a, b, c = inertia
    # The triangle inequality is what a real body satisfies; MuJoCo rejects violations too.
    require(a + b >= c and b + c >= a and a + c >= b, ModelError,
            f"{name} {inertia} violates the triangle inequality Ixx + Iyy >= Izz (and permutations)")
