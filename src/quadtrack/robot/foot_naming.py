"""The foot geoms of a user's MJCF, named: a mapping's foot may be a geom, a site or a body.

The world finds each foot's contact by its geom's name (``RobotNames.foot_geoms``), and the
controller reads the foot sphere from it (``robot.leg_reading``).  A mapping may name the foot
sphere itself, a site (the sphere collision geom of its body nearest to it) or a body (its one
sphere collision geom); Menagerie's A1 and ANYmal feet are unnamed geoms in the calf bodies, so an
unnamed one is given the name ``quadtrack_{leg}_foot`` on the ``MjSpec`` (added, as everything the
mapping adds is).
"""

from __future__ import annotations

import numpy as np

from quadtrack.errors import ModelError, require


def _is_collision_sphere(mujoco, geom) -> bool:
    return geom.type == mujoco.mjtGeom.mjGEOM_SPHERE and bool(geom.contype or geom.conaffinity)


def name_feet(spec, feet: dict[str, str], prefix: str) -> tuple[str, ...]:
    """The foot geoms' names (in the order of ``feet``, leg -> the mapping's name), naming unnamed
    ones ``{prefix}{leg}_foot`` in ``spec``.  One-line ModelError (``legs.{leg}.foot: ...``) when
    the name is no geom, site or body, or the body has no (or several) sphere collision geoms."""
    import mujoco

    out = []
    for leg, name in feet.items():
        field = f"legs.{leg}.foot"
        if spec.geom(name) is not None:
            out.append(name)
            continue
        site, body = spec.site(name), spec.body(name)
        require(site is not None or body is not None, ModelError,
                f"{field}: the model has no geom, site or body {name!r}")
        owner = site.parent if site is not None else body
        spheres = [g for g in owner.geoms if _is_collision_sphere(mujoco, g)]
        require(bool(spheres), ModelError, f"{field}: body {owner.name!r} has no sphere collision geom (found "
                f"{len(owner.geoms)} geoms, none a sphere that collides); allowed: a body with one, or a sphere geom")
        if site is not None:
            geom = min(spheres, key=lambda g: float(np.linalg.norm(np.asarray(g.pos) - np.asarray(site.pos))))
        else:
            require(len(spheres) == 1, ModelError, f"{field}: body {name!r} has {len(spheres)} sphere collision "
                    "geoms; allowed: one (or name the geom, or a site next to it)")
            geom = spheres[0]
        if not geom.name:
            geom.name = f"{prefix}{leg}_foot"
        out.append(geom.name)
    return tuple(out)
