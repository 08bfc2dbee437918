"""Where the target is, relative to the camera, from its feature rays and the known feature layout.

The virtual points already assume the target's feature layout (``e = 0`` puts the end effector on
the grasp point only because the virtual points have the board's shape), so the layout is no new
knowledge.  The layout's vertical extent fixes the range; its columns fix the board's heading.

For a point ``i`` of the layout at height offset ``rho_iz`` from the grasp point, seen along the
world-frame ray ``r_i`` from the camera, the tangent of its elevation is::

    tan(el_i) = r_iz / |r_i,xy| = (z_T - z_c + rho_iz) / d_i

Points in one vertical column (the same x-y offset) share the horizontal distance ``d_k``, so over a
column ``tan(el_i)`` is affine in ``rho_iz`` with slope ``1 / d_k``: the least-squares slope gives
``d_k`` whatever the camera's pitch or the target's height, and the column stands at
``P_k = d_k mean(r_i,xy / |r_i,xy|)``.  The rotation about z that takes the columns' offsets onto the
``P_k`` is the board's heading ``psi_T`` (2-D Procrustes), and the grasp point is
``mean(P_k) - Rz(psi_T) mean(rho_k,xy)`` horizontally, ``mean(tan(el_i) d_i - rho_iz)`` vertically
(relative to the camera).  A layout without such columns is fitted as one column.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np


class TargetFix(NamedTuple):
    """One measurement of the target's position.

    Attributes:
        p_rel: grasp point minus camera centre, world axes (3,) (m).
        range_h: horizontal distance camera -> target (m).
        ray: unit vector from the camera toward the grasp point, world axes (3,).
        heading: the target frame's heading about z (rad), ``None`` for a layout without columns.
    """

    p_rel: np.ndarray
    range_h: float
    ray: np.ndarray
    heading: float | None = None


class _Layout(NamedTuple):
    """A feature layout's constants, computed once per layout (Python floats: the per-tick fit is a
    few dozen scalar operations, which NumPy's per-call overhead would dominate).

    Attributes:
        columns: per column, the member indices, the members' height offsets about the column's
            mean ``dz`` (m), ``dz . dz`` (m^2) and the column's x-y offset (x, y) (m).
        heights: every point's height offset ``rho_iz`` (m), (m,).
        centre: the mean of the columns' x-y offsets (x, y) (m).
    """

    columns: tuple[tuple[tuple[int, ...], tuple[float, ...], float, tuple[float, float]], ...]
    heights: tuple[float, ...]
    centre: tuple[float, float]


@functools.lru_cache(maxsize=16)
def _layout(rho_bytes: bytes, m: int) -> _Layout:
    """The layout's columns (points sharing their x-y offset); a layout with no column of two
    points at distinct heights is one column."""
    rho = np.frombuffer(rho_bytes, dtype=float).reshape(m, 3)
    keys = np.round(rho[:, :2], 6)
    groups = [np.all(keys == key, axis=1) for key in np.unique(keys, axis=0)]
    if not all(g.sum() >= 2 and np.ptp(rho[g, 2]) > 0 for g in groups):
        groups = [np.ones(m, dtype=bool)]
    columns = []
    for members in groups:
        idx = np.flatnonzero(members)
        dz = rho[idx, 2] - rho[idx, 2].mean()
        columns.append((tuple(idx.tolist()), tuple(dz.tolist()), float(dz @ dz),
                        tuple(rho[idx, :2].mean(axis=0).tolist())))
    centre = _mean([c[3][0] for c in columns]), _mean([c[3][1] for c in columns])
    return _Layout(tuple(columns), tuple(rho[:, 2].tolist()), centre)


def _mean(values: list[float]) -> float:
    """The mean, summed in order from the first value (NumPy's order for fewer than 8 values, so
    the fit is bit for bit the array formula's)."""
    total = values[0]
    for v in values[1:]:
        total += v
    return total / len(values)


class _Columns(NamedTuple):
    """The columns as seen: horizontal position of each (k of (x, y)) (m), horizontal distance of
    each point (m,) (m), the tangent of each ray's elevation (m,) and its horizontal part (m,)."""

    positions: list[tuple[float, float]]
    dist: list[float]
    tan_el: list[float]
    horiz: list[float]


def _columns(rays: np.ndarray, layout: _Layout) -> _Columns | None:
    """Per column of the layout: its horizontal position from the least-squares slope of
    ``tan(el_i)`` over ``rho_iz`` (module docstring); ``None`` when the rays do not fit it."""
    horiz = np.hypot(rays[:, 0], rays[:, 1]).tolist()
    if min(horiz) < 1e-6:
        return None
    rx, ry, rz = rays[:, 0].tolist(), rays[:, 1].tolist(), rays[:, 2].tolist()
    tan_el = [z / h for z, h in zip(rz, horiz, strict=True)]
    dist = [0.0] * len(horiz)
    positions = []
    for idx, dz, var, _offset in layout.columns:
        if var <= 0.0:
            return None
        t = [tan_el[i] for i in idx]
        t_mean = _mean(t)
        slope = 0.0
        for dz_j, t_j in zip(dz, t, strict=True):
            slope += dz_j * (t_j - t_mean)
        slope /= var
        if not slope > 1e-3:
            return None
        for i in idx:
            dist[i] = 1.0 / slope
        positions.append((_mean([rx[i] / horiz[i] for i in idx]) / slope,
                          _mean([ry[i] / horiz[i] for i in idx]) / slope))
    return _Columns(positions, dist, tan_el, horiz)


def _fit(rays_world: np.ndarray, offsets: np.ndarray) -> tuple[_Columns | None, _Layout]:
    rho = np.ascontiguousarray(offsets, dtype=float)
    layout = _layout(rho.tobytes(), len(rho))
    return _columns(np.asarray(rays_world, dtype=float), layout), layout


def layout_fix(rays_world: np.ndarray, offsets: np.ndarray, min_range: float = 0.05) -> TargetFix | None:
    """The target's position from its feature rays (m, 3) (unit, world axes) and layout ``offsets``
    (m, 3) (m, target frame, from the grasp point).  ``None`` when the rays do not fit a vertical
    layout in front of the camera (a degenerate or mismatched detection)."""
    cols, layout = _fit(rays_world, offsets)
    if cols is None or min(cols.dist) < min_range:
        return None
    col_offsets = [c[3] for c in layout.columns]
    heading = _heading(cols.positions, col_offsets) if len(cols.positions) >= 2 else None
    c, s = (1.0, 0.0) if heading is None else (math.cos(heading), math.sin(heading))
    cx, cy = layout.centre
    x = _mean([p[0] for p in cols.positions]) - (c * cx - s * cy)
    y = _mean([p[1] for p in cols.positions]) - (s * cx + c * cy)
    height = _mean([t * d - rz for t, d, rz in zip(cols.tan_el, cols.dist, layout.heights, strict=True)])
    p_rel = np.array([x, y, height])
    n = math.sqrt(x * x + y * y + height * height)
    return TargetFix(p_rel=p_rel, range_h=float(np.hypot(x, y)), ray=p_rel / n, heading=heading)


def point_distances(rays_world: np.ndarray, offsets: np.ndarray) -> np.ndarray | None:
    """Distance (m) from the camera to each feature point (m,), from its ray (m, 3) (unit, world axes)
    and the layout ``offsets`` (m, 3): the column's horizontal distance ``d_i`` over the ray's
    horizontal part, ``d_i / |r_i,xy|``.  ``None`` when the rays do not fit the layout."""
    cols, _ = _fit(rays_world, offsets)
    if cols is None:
        return None
    return np.array([d / h for d, h in zip(cols.dist, cols.horiz, strict=True)])


def _heading(positions: list[tuple[float, float]], col_offsets: list[tuple[float, float]]) -> float:
    """The rotation about z (rad) taking the columns' offsets onto their seen positions (2-D Procrustes)."""
    px, py = _mean([p[0] for p in positions]), _mean([p[1] for p in positions])
    ox, oy = _mean([o[0] for o in col_offsets]), _mean([o[1] for o in col_offsets])
    cross = dot = None
    for (Px, Py), (Ox, Oy) in zip(positions, col_offsets, strict=True):
        dPx, dPy, dRx, dRy = Px - px, Py - py, Ox - ox, Oy - oy
        c_i, d_i = dRx * dPy - dRy * dPx, dRx * dPx + dRy * dPy
        cross, dot = (c_i, d_i) if cross is None else (cross + c_i, dot + d_i)
    return math.atan2(cross, dot)


def layout_heading(rays_world: np.ndarray, offsets: np.ndarray) -> float | None:
    """The target frame's heading about z (rad; 0 when its y axis is the world's) from the rays (m, 3)
    of a layout whose points stand in vertical columns: each column's vertical extent gives its own
    distance, hence its position; the heading turns the offsets' columns onto the seen ones.
    ``None`` without two such columns."""
    cols, layout = _fit(rays_world, offsets)
    if cols is None or len(cols.positions) < 2:
        return None
    return _heading(cols.positions, [c[3] for c in layout.columns])
