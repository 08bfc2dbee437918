"""MJCF text of a ``mujoco.MjSpec`` that compiles back to the same model, bit for bit.

``MjSpec.to_xml`` prints numbers with about six significant digits (MuJoCo's full-precision switch
is not exposed to Python), so a body placed at ``0.1234567`` m comes back some 1e-7 m away.  That
is far below any physical tolerance, but it changes a closed-loop run in the sixth digit and breaks
a round trip (``quadtrack robot export``, then ``--robot FILE.yaml``) meant to reproduce a run.
:func:`exact_xml` takes MuJoCo's XML and rewrites every number that differs from the spec's value
with the shortest decimal that parses back to the same double (Python's ``repr``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from quadtrack.errors import ConfigError

#: XML attribute -> spec field, where the names differ (per element tag; ``*`` for any).
_RENAMED: dict[str, dict[str, str]] = {
    "inertial": {"pos": "ipos", "quat": "iquat", "diaginertia": "inertia", "fullinertia": "fullinertia"},
    "camera": {"sensorsize": "sensor_size", "focalpixel": "focal_pixel", "principalpixel": "principal_pixel",
               "focal": "focal_length", "principal": "principal_length"},
}
#: element tag -> the spec's finder of that kind (``spec.<finder>(name)``).
_FINDERS = {"body": "body", "joint": "joint", "freejoint": "joint", "geom": "geom", "site": "site",
            "camera": "camera", "light": "light", "general": "actuator", "motor": "actuator",
            "position": "actuator", "velocity": "actuator"}


def _spec_element(spec, element: ET.Element, parent: ET.Element | None):
    if element.tag == "inertial" and parent is not None and parent.tag == "body":
        return spec.body(parent.get("name")) if parent.get("name") else None
    finder, name = _FINDERS.get(element.tag), element.get("name")
    if finder is None or name is None:
        return None
    return getattr(spec, finder)(name)


def _numbers(text: str) -> list[float] | None:
    try:
        return [float(t) for t in text.split()]
    except ValueError:
        return None


def _full(value) -> np.ndarray | None:
    arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    return arr if np.all(np.isfinite(arr)) and np.any(arr != 0) else None


def _keep_source_form(element: ET.Element, obj) -> None:
    """Where MuJoCo writes a derived form (a full inertia as principal moments and axes, a capsule's
    ``fromto`` as pos, quat and half-length), write the spec's own form instead."""
    if element.tag == "inertial" and _full(getattr(obj, "fullinertia", None)) is not None:
        for attr in ("quat", "diaginertia"):
            element.attrib.pop(attr, None)
        element.set("fullinertia", " ".join(repr(float(v)) for v in obj.fullinertia))
    elif element.tag == "geom" and _full(getattr(obj, "fromto", None)) is not None:
        for attr in ("pos", "quat"):
            element.attrib.pop(attr, None)
        element.set("fromto", " ".join(repr(float(v)) for v in obj.fromto))
        if "size" in element.attrib:
            element.set("size", element.get("size").split()[0])


def exact_xml(spec) -> str:
    """``spec.to_xml()`` with every number the spec holds written in full (shortest exact) precision.

    Numbers of unnamed elements other than a body's ``inertial`` are left as MuJoCo wrote them (the
    built-in robots name every element).
    """
    root = ET.fromstring(spec.to_xml())
    parents = {child: parent for parent in root.iter() for child in parent}
    for element in root.iter():
        obj = _spec_element(spec, element, parents.get(element))
        if obj is None:
            continue
        _keep_source_form(element, obj)
        renamed = {**_RENAMED.get(element.tag, {})}
        for attr, text in element.attrib.items():
            written = _numbers(text)
            value = getattr(obj, renamed.get(attr, attr), None)
            if written is None or value is None:
                continue
            exact = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
            if exact.size < len(written):
                continue
            tokens = text.split()
            for i, w in enumerate(written):
                # only what MuJoCo rounded; a value it derived (a capsule's half-length from fromto) stays
                if w != exact[i] and abs(w - exact[i]) <= 1e-5 * abs(exact[i]) + 1e-9:
                    tokens[i] = repr(float(exact[i]))
            element.set(attr, " ".join(tokens))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def export_robot(robot, out_dir) -> tuple[Path, Path]:
    """Write ``robot`` (a :class:`~quadtrack.robot.model.RobotModel`) as ``DIR/<name>.xml`` (exact
    MJCF of its spec, actuators and sensors included) and ``DIR/<name>.yaml`` (its mapping file, for
    ``--robot DIR/<name>.yaml``); returns both paths."""
    import yaml

    from quadtrack.robot.mapping import mapping_dict

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(robot.name).stem
    xml_path, yaml_path = out / f"{stem}.xml", out / f"{stem}.yaml"
    header = (f"# quadtrack robot mapping of {stem}.xml: `quadtrack run SCENARIO --robot {yaml_path.name}`\n"
              "# (fields: the docstring of quadtrack.robot.mapping)\n")
    texts = {xml_path: exact_xml(robot.spec()),
             yaml_path: header + yaml.safe_dump(mapping_dict(robot, xml_path.name), sort_keys=False, width=1000)}
    for path in texts:
        if path.is_dir():
            raise ConfigError(f"--out {out}: {path.name} there is a folder; allowed: a folder without one")
    for path, text in texts.items():  # whole files or none: a temporary name, then a rename
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise ConfigError(f"--out {out}: cannot write {path.name} ({exc.strerror or exc}); "
                              "allowed: a writable folder") from None
    return xml_path, yaml_path
