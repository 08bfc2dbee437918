"""`quadtrack reproduce`: one page with every part's figures and numbers read from its own files;
a rerun skips every finished run and rewrites nothing but the page."""

import json
import re

import pytest

from quadtrack.cli import main
from quadtrack.experiments.campaigns.reproduce_plan import build_plan


def test_the_plan_runs_the_paper_s_setting_with_its_seeds():
    parts = {p.key: p for p in build_plan(grasp_trials=50, motion_trials=0)}
    assert {"fig5-line-0.3", "fig5-accel-0.03", "fig6-s-curve", "fig8-grasp-0.1", "wosto-line-0.5",
            "table-grasp-static", "table-grasp-0.1", "ablation-ground-truth", "ablation-no-virtual-camera",
            "ablation-explicit-sto", "ablation-no-arm-centering", "realistic-line-0.3"} == set(parts)
    assert all(t.config.observer == "sto" for p in parts.values() for t in p.trials)
    seeds = [t.config.seed for t in parts["table-grasp-0.1"].trials]
    assert seeds == list(range(100, 150))  # the README's `quadtrack sweep grasp-0.1 --seed 100`
    assert [t.config.seed for t in parts["table-grasp-static"].trials] == list(range(50))
    assert parts["ablation-explicit-sto"].trials[0].config.ibvs.sto.discretization == "explicit"
    assert parts["ablation-no-arm-centering"].trials[0].config.ibvs.law.arm_centering_gain == 0.0
    assert parts["ablation-ground-truth"].trials[0].config.features == "ground-truth"
    assert parts["ablation-no-virtual-camera"].trials[0].config.ibvs.virtual_camera is False
    assert all(t.config.ibvs.virtual_camera for k, p in parts.items() if k != "ablation-no-virtual-camera"
               for t in p.trials)
    assert parts["fig5-line-0.3"].trials[0].compare_baseline


@pytest.mark.system
def test_reproduce_writes_one_page_from_its_runs_and_resumes(tmp_path):
    out = tmp_path / "report"
    argv = ["reproduce", "--out", str(out), "--duration", "1.5", "--grasp-trials", "1", "--motion-trials", "0"]
    assert main(argv) == 0
    page = (out / "index.html").read_text()
    images = re.findall(r'<img src="([^"]+)"', page)
    assert len(images) >= 10 and all((out / src).is_file() for src in images)
    line = json.loads((out / "fig5-line-0.3" / "metrics.json").read_text())
    assert f"mean error {line['velocity_error_mean_mps']:.3f} m/s" in page
    assert f"{line['baseline_woSTO']['ee_target_distance_mean_m']:.3f} m" in page
    summary = json.loads((out / "table-grasp-static" / "summary.json").read_text())
    assert summary["trials"] == 1 and f"{summary['success_rate']:.0%}" in page
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "index.html"}
    assert main(argv) == 0
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "index.html"}
    runs = {p: s for p, s in stamps.items() if "summary" not in p.name}  # summaries are rebuilt from the runs
    assert {p: after[p] for p in runs} == runs
    n = sum(len(p.trials) for p in build_plan(grasp_trials=1, motion_trials=0, duration=1.5))
    page = (out / "index.html").read_text()
    assert f"{n} of {n} runs were already done" in page
    assert f"quadtrack reproduce --out {out} --workers 2 --backend local --grasp-trials 1 --motion-trials 0 " \
           "--duration 1.5" in page
