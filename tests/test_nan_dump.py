"""The NaN dump and ``quadtrack replay``: a NaN latch leaves a dump; the replay reaches the same
state, and says so when it does not."""

import json

import numpy as np
import pytest

from quadtrack.experiments.debug.nan_dump import DUMP_NAME, STATE_KEYS, compare_dumps, load_dump, write_dump


@pytest.fixture(scope="module")
def dump(tmp_path_factory):
    from quadtrack.experiments.campaigns.fault_campaign import T_FAULT, FaultClass, _run
    from quadtrack.sim.faults import FaultSpec

    out = tmp_path_factory.mktemp("nan")
    fc = FaultClass("nan", "", (FaultSpec("sensor", T_FAULT, 0.05, channel="dq_arm", value="inf"),))
    result = _run(fc, out)
    assert result.metrics["safe_stop"]["cause"] == "non_finite"
    return out / DUMP_NAME


def test_a_nan_latch_writes_a_dump_with_the_state_and_the_config(dump):
    arrays = load_dump(dump)
    stop = json.loads(str(arrays["safe_stop_json"]))
    assert stop["cause"] == "non_finite" and float(arrays["t"]) == pytest.approx(stop["t_s"])
    config = json.loads(str(arrays["config_json"]))
    assert config["faults"][0]["channel"] == "dq_arm" and int(arrays["seed"]) == config["seed"]
    assert np.all(np.isfinite(arrays["mj_state"])) and np.all(np.isfinite(arrays["ctrl"]))


def test_replay_reaches_the_same_state(dump, capsys):
    from quadtrack.cli import main

    assert main(["replay", str(dump)]) == 0
    assert "identical" in capsys.readouterr().out


def test_replay_says_so_when_the_state_differs(dump, tmp_path):
    from quadtrack.cli import main

    arrays = load_dump(dump)
    arrays["mj_state"] = arrays["mj_state"].copy()
    arrays["mj_state"][3] += 1e-12
    tampered = tmp_path / DUMP_NAME
    write_dump(tampered, arrays)
    assert main(["replay", str(tampered)]) == 1
    diff = compare_dumps(arrays, load_dump(dump))
    assert diff["mj_state"] == pytest.approx(1e-12, rel=0.5)
    assert all(diff[k] == 0 for k in STATE_KEYS if k != "mj_state")


def test_a_file_that_is_not_a_dump_is_refused(tmp_path, capsys):
    from quadtrack.cli import main

    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not an npz")
    assert main(["replay", str(bad)]) == 2
    assert main(["replay", str(tmp_path / "missing.npz")]) == 2
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    assert main(["replay", str(tmp_path / "other.npz")]) == 2
    truncated = tmp_path / "truncated.npz"  # a dump cut short (a full disk, a copy stopped half way)
    np.savez_compressed(truncated, config_json=np.array("{}"), t=np.zeros(1000))
    truncated.write_bytes(truncated.read_bytes()[:-30])
    assert main(["replay", str(truncated)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("quadtrack: error: dump") for line in err)
    assert err[3] == (f"quadtrack: error: dump {truncated} is damaged or not a .npz file (BadZipFile: File is not "
                      "a zip file); allowed: a whole .npz written by quadtrack")
