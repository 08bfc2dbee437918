"""``DIR/index.html`` of ``quadtrack reproduce``: each figure beside what the paper reports, a
table of ours against the paper, and the machine, versions, seeds and command behind every
number.  Every number on the page is read from the files of this ``DIR`` (``metrics.json``,
``summary.json``); the figures are the runs' own PNGs, linked relatively."""

from __future__ import annotations

import html
import json
import platform
from pathlib import Path
from typing import Any

from quadtrack.experiments.campaigns.reproduce_plan import PAPER_GRASP, Part

STYLE = """body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:left}
th{background:#eee}figure{display:inline-block;margin:0 1em 1em 0;vertical-align:top;width:370px}
figure img{width:100%;border:1px solid #ccc}figcaption{font-size:90%}code{background:#f4f4f4;padding:1px 3px}
.paper{background:#f6f8ff;border-left:4px solid #4a6fd0;padding:6px 10px}section{margin-bottom:2em}"""


def _fmt(value: Any, unit: str = "", digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


def _read(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("quadtrack", "numpy", "scipy", "mujoco", "numba", "opencv-python-headless", "daqp", "ray"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            pass
    return out


def _comparison(parts: dict[str, Part], out: Path) -> list[tuple[str, str, str, str]]:
    """(experiment, paper, ours, where) rows, each of ours read from this report's files."""
    rows = []
    m = {k: _read(out / k / "metrics.json") for k, p in parts.items() if p.kind == "run"}

    def base(key: str) -> dict[str, Any]:
        return (m.get(key) or {}).get("baseline_woSTO") or {}

    if m.get("fig5-line-0.3"):
        a = m["fig5-line-0.3"]
        rows.append(("Line 0.3 m/s: velocity estimate (Fig. 5a)", "accurate",
                     f"mean error {_fmt(a['velocity_error_mean_mps'], ' m/s')}", "fig5-line-0.3"))
        rows.append(("Line 0.3 m/s: tracking, STO vs woSTO (Fig. 5b)", "STO tracks; woSTO fails",
                     f"distance mean {_fmt(a['ee_target_distance_mean_m'], ' m')} vs "
                     f"{_fmt(base('fig5-line-0.3').get('ee_target_distance_mean_m'), ' m')}", "fig5-line-0.3"))
    if m.get("fig5-accel-0.03"):
        rows.append(("Ramp 0.03 m/s²: velocity estimate (Fig. 5c)", "accurate",
                     f"mean error {_fmt(m['fig5-accel-0.03']['velocity_error_mean_mps'], ' m/s')}",
                     "fig5-accel-0.03"))
    if m.get("fig6-s-curve"):
        a = m["fig6-s-curve"]
        rows.append(("S-curve: tracking, STO vs woSTO (Fig. 6b)", "STO: the smaller error",
                     f"distance mean {_fmt(a['ee_target_distance_mean_m'], ' m')} vs "
                     f"{_fmt(base('fig6-s-curve').get('ee_target_distance_mean_m'), ' m')}", "fig6-s-curve"))
    if m.get("wosto-line-0.5"):
        b = base("wosto-line-0.5")
        rows.append(("Line 0.5 m/s: woSTO", "target leaves the view",
                     f"woSTO target lost: {_fmt(b.get('target_lost'))}, in view "
                     f"{_fmt(b.get('target_in_view_fraction'))}; STO distance mean "
                     f"{_fmt(m['wosto-line-0.5']['ee_target_distance_mean_m'], ' m')}", "wosto-line-0.5"))
    ref = m.get("fig5-line-0.3")
    for key, what, paper, field, unit in (
            ("ablation-ground-truth", "Line 0.3 m/s, ground-truth features", "–", "ee_target_distance_mean_m", " m"),
            ("ablation-no-virtual-camera", "Line 0.3 m/s, no virtual camera",
             "roll/pitch seriously affect the end effector (no experiment)", "ee_target_distance_mean_m", " m"),
            ("ablation-explicit-sto", "Line 0.3 m/s, explicit STO", "–", "velocity_error_mean_mps", " m/s")):
        if m.get(key) and ref:
            rows.append((f"{what} (vs the Fig. 5 run)", paper, f"{field}: {_fmt(m[key][field], unit)} vs "
                         f"{_fmt(ref[field], unit)}", key))
    if m.get("ablation-no-arm-centering") and m.get("wosto-line-0.5"):
        rows.append(("Line 0.5 m/s, arm centering off (the paper's law) vs on", "–",
                     f"distance mean {_fmt(m['ablation-no-arm-centering']['ee_target_distance_mean_m'], ' m')} vs "
                     f"{_fmt(m['wosto-line-0.5']['ee_target_distance_mean_m'], ' m')}", "ablation-no-arm-centering"))
    for name, (rate, err) in PAPER_GRASP.items():
        s = _read(out / f"table-{name}" / "summary.json")
        if s:
            rows.append((f"Grasp {name} ({s['trials']} trials)", f"{rate:.0%}, {err} m (hardware)",
                         f"{s['success_rate']:.0%}, {_fmt(s['grasp_error_mean_m'], ' m', 4)}", f"table-{name}"))
    return rows


def _section(part: Part, out: Path) -> str:
    folder = out / part.key
    h = [f'<section id="{part.key}"><h2>{html.escape(part.title)}</h2>']
    if part.paper:
        h.append(f'<p class="paper"><b>Paper:</b> {html.escape(part.paper)}</p>')
    figures = list(part.figures)
    if part.kind == "run":
        metrics = _read(folder / "metrics.json") or {}
        keys = ("ee_target_distance_mean_m", "ee_target_distance_final_m", "velocity_error_mean_mps",
                "target_in_view_fraction", "target_lost", "fell", "grasp_success", "grasp_error_m",
                "real_time_factor")
        cells = "".join(f"<tr><td>{k}</td><td>{_fmt(metrics.get(k))}</td>"
                        f"<td>{_fmt((metrics.get('baseline_woSTO') or {}).get(k))}</td></tr>"
                        for k in keys if k in metrics)
        h.append(f"<table><tr><th>metric (this run)</th><th>STO</th><th>woSTO</th></tr>{cells}</table>")
        c = part.trials[0].config
        h.append(f"<p>scenario {c.scenario}, seed {c.seed}, {c.duration:g} s, world {c.world}, features "
                 f"{c.features}, sensors {getattr(c, 'sensors', 'ideal')}; means over t ≥ {c.settle:g} s.</p>")
    else:
        summary = _read(folder / "summary.json") or {}
        if part.kind == "grasp":
            h.append(f"<p>success {summary.get('success_rate', 0):.0%} of {summary.get('trials')} trials, "
                     f"grasp error mean {_fmt(summary.get('grasp_error_mean_m'), ' m', 4)}, failures: "
                     f"{html.escape(json.dumps(summary.get('failures', [])))}; seeds "
                     f"{part.trials[0].config.seed}–{part.trials[-1].config.seed}.</p>")
        else:
            keys = ("trials", "success_rate", "distance_mean_m", "velocity_error_mean_mps",
                    "convergence_time_median_s", "reacquisitions", "falls")
            h.append("<table>" + "".join(f"<tr><td>{k}</td><td>{_fmt(summary.get(k))}</td></tr>" for k in keys)
                     + "</table>")
            figures += [(p, p.removesuffix(".png").replace("_", " ")) for p in summary.get("plots", [])]
    for name, caption in figures:
        if (folder / name).is_file():
            h.append(f'<figure><img src="{part.key}/{name}" alt="{html.escape(caption)}">'
                     f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    h.append(f"<p>Command: <code>{html.escape(part.command)}</code> (files in <code>{part.key}/</code>)</p>")
    h.append("</section>")
    return "\n".join(h)


def write_report(out: Path, parts: list[Part], command: str, wall_s: float, done_before: int) -> Path:
    """Write ``out/index.html``; returns its path."""
    import os

    by_key = {p.key: p for p in parts}
    rows = _comparison(by_key, out)
    table = "".join(f'<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td><td>{html.escape(c)}</td>'
                    f'<td><a href="#{k}">{k}</a></td></tr>' for a, b, c, k in rows)
    versions = ", ".join(f"{k} {v}" for k, v in _versions().items())
    n_figures = sum(1 for p in parts for name, _ in p.figures if (out / p.key / name).is_file())
    n_figures += sum(len((_read(out / p.key / "summary.json") or {}).get("plots", [])) for p in parts
                     if p.kind == "motions")
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>quadtrack: the paper reproduced</title>
<style>{STYLE}</style></head><body>
<h1>Dynamic object tracking for a quadruped manipulator — reproduced</h1>
<p>Zhang et al., <i>Dynamic Object Tracking for Quadruped Manipulator with Spherical Image-Based Approach</i>,
in this project's MuJoCo simulation.  {n_figures} figures; every number below is read from this folder's
<code>metrics.json</code> / <code>summary.json</code>.  The paper's grasp figures are from hardware (YOLO on
a teddy bear), ours from simulation (ArUco board).</p>
<h2>Ours against the paper</h2>
<table><tr><th>experiment</th><th>paper</th><th>ours</th><th>part</th></tr>{table}</table>
{"".join(_section(p, out) for p in parts)}
<section><h2>How this page was made</h2>
<p>Command: <code>{html.escape(command)}</code>; this invocation took {wall_s:.0f} s of wall time
({done_before} of {sum(len(p.trials) for p in parts)} runs were already done and skipped).</p>
<p>Machine: {html.escape(platform.platform())}, {os.cpu_count()} CPUs ({html.escape(platform.processor() or
platform.machine())}).  Versions: {html.escape(versions)}.</p>
<p>Each part's folder holds the <code>config.json</code> of every run (seed, gains, target motion):
<code>quadtrack run --config PART/config.json</code> repeats it exactly.</p></section>
</body></html>
"""
    path = out / "index.html"
    tmp = out / ".index.html.tmp"
    tmp.write_text(page)
    tmp.replace(path)
    return path
