"""The fault campaign (``quadtrack faults``): every class survives in the full closed loop.

Each class is a real MuJoCo run with its fault injected; ``run_class`` checks the campaign's
criteria (no crash, nothing non-finite or out of range reached the simulator, standing or in a
recorded safe stop) and the class's own expectation.  The classes that render images are slow.
"""

import json

import pytest

from quadtrack.experiments.campaigns.fault_campaign import campaign, run_class

CLASSES = {fc.name: fc for fc in campaign()}
IMAGE = [n for n, fc in CLASSES.items() if fc.features == "image"]
FAST = [n for n in CLASSES if n not in IMAGE]


@pytest.mark.parametrize("name", FAST)
def test_fault_class_survives(name, tmp_path):
    row = run_class(CLASSES[name], tmp_path)
    assert row["survived"], row["detail"]


@pytest.mark.closed_loop
@pytest.mark.parametrize("name", IMAGE)
def test_image_fault_class_survives(name, tmp_path):
    row = run_class(CLASSES[name], tmp_path)
    assert row["survived"], row["detail"]


def test_a_class_whose_expectation_fails_is_reported_not_survived(tmp_path):
    """The judge can say no: a NaN gyro that is *expected* not to stop the robot fails the class."""
    import dataclasses

    from quadtrack.experiments.campaigns.fault_campaign import no_stop

    fc = dataclasses.replace(CLASSES["sensor_nan_gyro"], expect=no_stop())
    row = run_class(fc, tmp_path)
    assert not row["survived"] and "unexpected safe stop" in row["detail"]


def test_the_safe_stop_is_in_the_run_metrics(tmp_path):
    """``quadtrack run --config`` with a fault: metrics.json says when, why and what the stop did."""
    import dataclasses

    from quadtrack.cli import main
    from quadtrack.experiments.campaigns.fault_campaign import _config
    from quadtrack.experiments.run.config import save_config

    config = dataclasses.replace(_config(CLASSES["exception_mpc"]), duration=2.0)
    save_config(config, tmp_path / "config.json")
    assert main(["run", "--config", str(tmp_path / "config.json"), "--no-plots", "--out", str(tmp_path / "r")]) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    stop = metrics["safe_stop"]
    assert stop["cause"] == "exception" and stop["action"] == "stand" and 1.5 <= stop["t_s"] < 1.52
    assert "MPC raised InjectedFault" in stop["detail"]
    assert metrics["faults"]["violations"] == [] and not metrics["fell"]
    assert metrics["faults"]["final_base_height_m"] > 0.35


def test_faults_command_writes_faults_json(tmp_path):
    from quadtrack.cli import main

    out = tmp_path / "campaign"
    assert main(["faults", "--only", "target_lost_1_frame,invalid_config", "--out", str(out)]) == 0
    report = json.loads((out / "faults.json").read_text())
    assert report["survived_all"] is True
    assert [c["name"] for c in report["classes"]] == ["target_lost_1_frame", "invalid_config"]
    assert all(set(c) >= {"name", "survived", "detail"} for c in report["classes"])
    assert main(["faults", "--only", "meteor", "--out", str(out)]) == 2


@pytest.mark.closed_loop
def test_the_whole_campaign_survives(tmp_path):
    from quadtrack.cli import main

    assert main(["faults", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "faults.json").read_text())
    assert report["survived_all"] and report["n_classes"] >= 10


@pytest.mark.closed_loop
def test_the_whole_campaign_survives_with_realistic_sensors(tmp_path):
    from quadtrack.cli import main

    assert main(["faults", "--sensors", "realistic", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "faults.json").read_text())
    assert report["survived_all"] and report["sensors"] == "realistic"
    assert [s["name"] for s in report["skipped"]] == ["sensor_nan_attitude"]  # the 6-axis IMU has no attitude
