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


@functools.lru_cache(maxsize=16)
def _column_groups(rho_bytes: bytes, m: int) -> tuple[tuple[np.ndarray, np.ndarray, float, np.ndarray], ...]:
    """The layout's columns, computed once per layout: for each, the member indices, the members'
    height offsets about the column's mean ``dz`` (m), ``dz . dz`` (m^2) and the column's x-y offset
    (2,) (m).  A layout with no column of two points at distinct heights is one column."""
    rho = np.frombuffer(rho_bytes, dtype=float).reshape(m, 3)
    keys = np.round(rho[:, :2], 6)
    groups = [np.all(keys == key, axis=1) for key in np.unique(keys, axis=0)]
    if not all(g.sum() >= 2 and np.ptp(rho[g, 2]) > 0 for g in groups):
        groups = [np.ones(m, dtype=bool)]
    out = []
    for members in groups:
        idx = np.flatnonzero(members)
        dz = rho[idx, 2] - rho[idx, 2].mean()
        out.append((idx, dz, float(dz @ dz), rho[idx, :2].mean(axis=0)))
    return tuple(out)


def _columns(rays: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per column of the layout (points sharing their x-y offset): horizontal position (k, 2) (m),
    horizontal distance of each point (m,) (m) and the columns' x-y offsets (k, 2).  A layout with
    no column of two points at distinct heights is one column fitted by the shared slope."""
    horiz = np.hypot(rays[:, 0], rays[:, 1])
    if horiz.min() < 1e-6:
        return None
    tan_el = rays[:, 2] / horiz
    groups = _column_groups(np.ascontiguousarray(rho, dtype=float).tobytes(), len(rho))
    positions, offsets = [], []
    dist = np.empty(len(rho))
    for idx, dz, var, offset in groups:
        if var <= 0.0:
            return None
        t = tan_el[idx]
        slope = float(dz @ (t - t.mean())) / var
        if not slope > 1e-3:
            return None
        dist[idx] = 1.0 / slope
        positions.append((rays[idx, :2] / horiz[idx, None]).mean(axis=0) / slope)
        offsets.append(offset)
    return np.array(positions), dist, np.array(offsets)


def layout_fix(rays_world: np.ndarray, offsets: np.ndarray, min_range: float = 0.05) -> TargetFix | None:
    """The target's position from its feature rays (m, 3) (unit, world axes) and layout ``offsets``
    (m, 3) (m, target frame, from the grasp point).  ``None`` when the rays do not fit a vertical
    layout in front of the camera (a degenerate or mismatched detection)."""
    rays = np.asarray(rays_world, dtype=float)
    rho = np.asarray(offsets, dtype=float)
    cols = _columns(rays, rho)
    if cols is None:
        return None
    positions, dist, col_offsets = cols
    if dist.min() < min_range:
        return None
    heading = _heading(positions, col_offsets) if len(positions) >= 2 else None
    c, s = (1.0, 0.0) if heading is None else (math.cos(heading), math.sin(heading))
    centre = col_offsets.mean(axis=0)
    horizontal = positions.mean(axis=0) - np.array([c * centre[0] - s * centre[1], s * centre[0] + c * centre[1]])
    horiz = np.hypot(rays[:, 0], rays[:, 1])
    height = float(np.mean(rays[:, 2] / horiz * dist - rho[:, 2]))
    p_rel = np.array([horizontal[0], horizontal[1], height])
    n = float(np.linalg.norm(p_rel))
    return TargetFix(p_rel=p_rel, range_h=float(np.hypot(p_rel[0], p_rel[1])), ray=p_rel / n, heading=heading)


def point_distances(rays_world: np.ndarray, offsets: np.ndarray) -> np.ndarray | None:
    """Distance (m) from the camera to each feature point (m,), from its ray (m, 3) (unit, world axes)
    and the layout ``offsets`` (m, 3): the column's horizontal distance ``d_i`` over the ray's
    horizontal part, ``d_i / |r_i,xy|``.  ``None`` when the rays do not fit the layout."""
    rays = np.asarray(rays_world, dtype=float)
    cols = _columns(rays, np.asarray(offsets, dtype=float))
    if cols is None:
        return None
    return cols[1] / np.hypot(rays[:, 0], rays[:, 1])


def _heading(positions: np.ndarray, col_offsets: np.ndarray) -> float:
    """The rotation about z (rad) taking the columns' offsets onto their seen positions (2-D Procrustes)."""
    dP, dR = positions - positions.mean(axis=0), col_offsets - col_offsets.mean(axis=0)
    cross = float(np.sum(dR[:, 0] * dP[:, 1] - dR[:, 1] * dP[:, 0]))
    dot = float(np.sum(dR[:, 0] * dP[:, 0] + dR[:, 1] * dP[:, 1]))
    return math.atan2(cross, dot)


def layout_heading(rays_world: np.ndarray, offsets: np.ndarray) -> float | None:
    """The target frame's heading about z (rad; 0 when its y axis is the world's) from the rays (m, 3)
    of a layout whose points stand in vertical columns: each column's vertical extent gives its own
    distance, hence its position; the heading turns the offsets' columns onto the seen ones.
    ``None`` without two such columns."""
    cols = _columns(np.asarray(rays_world, dtype=float), np.asarray(offsets, dtype=float))
    if cols is None or len(cols[0]) < 2:
        return None
    return _heading(cols[0], cols[2])
