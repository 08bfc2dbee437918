"""``quadtrack walk --sensors realistic --seed N --friction MU``: locomotion alone under realistic sensing."""

import json

import pytest

from quadtrack.cli import main


def test_a_realistic_walk_records_its_profile_seed_and_the_friction_told_to_the_mpc(tmp_path):
    pytest.importorskip("mujoco")
    out = tmp_path / "walk"
    assert main(["walk", "--sensors", "realistic", "--seed", "3", "--vx", "0.5", "--duration", "1.5", "--no-plot",
                 "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    config = json.loads((out / "config.json").read_text())
    assert config["sensors"] == "realistic" and config["seed"] == 3
    assert config["world"]["noise"]["imu_orientation"] is False  # the controller's own attitude filter
    assert 0.5 <= metrics["ground_friction"] <= 1.0 == config["world"]["mismatch"]["ground_friction_range"][1]
    assert config["mismatch_drawn"]["ground_friction"] == metrics["ground_friction"]
    # the MPC is told the profile's least friction, never the drawn one
    assert config["locomotion"]["mpc"]["problem"]["mu"] == 0.5
    assert not metrics["fell"]


def test_a_fixed_friction_and_bad_input(tmp_path, capsys):
    from quadtrack.experiments.run.walk_run import walk_world

    world = walk_world("realistic", 0, friction=0.7)
    assert world.mismatch.ground_friction_range is None and world.least_friction == 0.7
    assert main(["walk", "--sensors", "noisy", "--out", str(tmp_path / "w")]) == 2
    assert "noisy" in capsys.readouterr().err
    assert main(["walk", "--friction", "-1", "--out", str(tmp_path / "w")]) == 2
    assert "--friction" in capsys.readouterr().err and not (tmp_path / "w").exists()
