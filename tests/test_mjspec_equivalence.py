"""The MjSpec builder (robot.mjcf, sim.scene) compiles to the model the former f-string MJCF gave."""

import numpy as np
import pytest

from quadtrack.robot.catalog import default_robot
from quadtrack.robot.description import RobotDescription
from quadtrack.sim.mujoco_runtime import import_mujoco
from quadtrack.sim.scene import build_model
from quadtrack.sim.world_config import WorldConfig

mujoco = import_mujoco()


def _arrays(m):
    out = {}
    for name in dir(m):
        if name.startswith("_") or name.startswith("name_") or name in ("names", "names_map", "tree_sleep_policy"):
            continue
        v = getattr(m, name)
        if isinstance(v, np.ndarray) and v.dtype != object:
            out[name] = v
    return out


def _compare(old, new, skip=()):
    a, b = _arrays(old), _arrays(new)
    assert set(a) == set(b)
    compared = 0
    for k in a:
        if k in skip:
            continue
        assert a[k].shape == b[k].shape, k
        if a[k].dtype.kind == "f":
            # the old MJCF wrote 12 significant digits
            np.testing.assert_allclose(b[k], a[k], rtol=1e-10, atol=1e-11, err_msg=k)
        else:
            np.testing.assert_array_equal(b[k], a[k], err_msg=k)
        compared += 1
    return compared


@pytest.mark.parametrize("target_kind", ["markers", "object"])
def test_world_model_is_the_former_mjcf(target_kind):
    from quadtrack.robot.mjcf_xml import world_xml

    desc, world = RobotDescription(), WorldConfig(target_kind=target_kind)
    xml, assets = world_xml(desc, world)
    old = mujoco.MjModel.from_xml_string(xml, assets=assets)
    new = build_model(desc, world)
    assert _compare(old, new) > 300
    for i in range(old.nbody):
        assert old.body(i).name == new.body(i).name
    for kind, n in (("joint", old.njnt), ("geom", old.ngeom), ("actuator", old.nu), ("sensor", old.nsensor),
                    ("site", old.nsite), ("camera", old.ncam)):
        assert [getattr(old, kind)(i).name for i in range(n)] == [getattr(new, kind)(i).name for i in range(n)]
    assert old.opt.timestep == new.opt.timestep and old.opt.integrator == new.opt.integrator
    assert (old.vis.global_.offwidth, old.vis.global_.offheight) == (new.vis.global_.offwidth,
                                                                     new.vis.global_.offheight)


def test_controller_model_is_the_former_mjcf():
    """The controller's model is the robot's spec: the same bodies, joints and inertias as the
    former robot-only MJCF, now with the actuators and sensors too (which M and n do not see)."""
    from quadtrack.robot.mjcf_xml import old_controller_xml

    desc = RobotDescription()
    old = mujoco.MjModel.from_xml_string(old_controller_xml(desc))
    new = default_robot().spec(desc).compile()
    skip = {k for k in _arrays(new) if k.startswith(("actuator_", "sensor_", "key_"))}
    assert _compare(old, new, skip) > 200
    d_old, d_new = mujoco.MjData(old), mujoco.MjData(new)
    rng = np.random.default_rng(0)
    for d in (d_old, d_new):
        d.qpos[:] = old.qpos0
    q = rng.uniform(-0.5, 0.5, old.nq - 7)
    v = rng.normal(0, 1, old.nv)
    for m, d in ((old, d_old), (new, d_new)):
        d.qpos[7:] += q
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
    M_old, M_new = np.zeros((old.nv, old.nv)), np.zeros((old.nv, old.nv))
    mujoco.mj_fullM(old, d_old, M_old)
    mujoco.mj_fullM(new, d_new, M_new)
    np.testing.assert_allclose(M_new, M_old, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(d_new.qfrc_bias, d_old.qfrc_bias, rtol=1e-10, atol=1e-10)
