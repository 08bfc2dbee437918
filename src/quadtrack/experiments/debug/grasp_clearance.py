"""Whether the open hand leaves room for the target's object at the grasp point (``robot check``).

A run servos the end-effector site onto the target's grasp point, where the graspable object
(``sim.world_config.WorldConfig.object_size``) sits.  If the open hand cannot take the object
there (the site too close to the palm, the fingers too far closed), the tool stands against the
object, which the target's carrier holds: the robot is held back by the target it follows, and a
grasp closes off the object.  :func:`grasp_clearance` puts the object at the site of the ready pose,
upright as the target presents it, with the fingers at the approach opening, and reports every
robot body that touches it and the deepest penetration (m).
"""

from __future__ import annotations

from typing import Any


def grasp_clearance(model, desc, open_width: float, world=None) -> dict[str, Any]:
    """The object's contacts with the robot at the ready pose's grasp site.

    Args:
        model: the robot (``robot.model.RobotModel``).  desc: the description its world is built from.
        open_width: the gripper's opening while approaching (m, ``grasp_config.open_width``).
        world: the world (``WorldConfig``, default the nominal one): the object's size.

    Returns:
        ``object_size_m`` (3,), ``touches`` (the robot bodies in contact, sorted) and
        ``penetration_m`` (the deepest contact's depth, 0 when none touches).
    """
    import mujoco

    from quadtrack.sim.scene import build_model, stand
    from quadtrack.sim.world_config import WorldConfig

    world = world or WorldConfig()
    m = build_model(desc, world, robot=model)
    d = mujoco.MjData(m)
    names = model.names
    def qadr(joints):
        return [int(m.joint(n).qposadr[0]) for n in joints]

    stand(d.qpos, desc, qadr(names.leg_joints), qadr(names.arm_joints))
    d.qpos[qadr(names.gripper_joints)] = desc.gripper.law.targets(open_width)
    mujoco.mj_kinematics(m, d)
    free = m.joint("target_object_free").qposadr[0]
    d.qpos[free:free + 3] = d.site_xpos[m.site(names.end_effector_site).id]
    d.qpos[free + 3:free + 7] = (1.0, 0.0, 0.0, 0.0)
    d.eq_active[m.equality("target_hold").id] = 0
    mujoco.mj_forward(m, d)
    obj, base = m.geom("target_object_geom").id, m.body(names.base_body).id
    touches, depth = set(), 0.0
    for c in d.contact[:d.ncon]:
        if obj not in (c.geom1, c.geom2) or c.dist >= 0.0:
            continue
        other = int(m.geom_bodyid[c.geom2 if c.geom1 == obj else c.geom1])
        if int(m.body_rootid[other]) == base:
            touches.add(m.body(other).name)
            depth = max(depth, -float(c.dist))
    return {"object_size_m": [float(s) for s in world.object_size], "touches": sorted(touches),
            "penetration_m": depth}


def clearance_warning(clearance: dict[str, Any]) -> str | None:
    """One line for the user when the open hand touches the object, else None."""
    if not clearance["touches"]:
        return None
    size = " x ".join(f"{s:g}" for s in clearance["object_size_m"])
    return (f"warning: the open hand touches the target's {size} m object at the grasp site "
            f"({', '.join(clearance['touches'])}; {1000 * clearance['penetration_m']:.1f} mm deep): "
            "the tool will stand against the target; move arm.end_effector_site out between the fingers")
