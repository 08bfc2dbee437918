"""The target in the MuJoCo world: a mocap carrier with ArUco markers (or a textured box) and a
graspable object at the grasp point.

Target frame T: parallel to the world (the target only translates), origin at the grasp point
``O_T``.  The four feature points are the corners of a square of side ``feature_side`` in the T
y-z plane, centred ``feature_drop`` below ``O_T``, ordered as seen by a robot looking along +x:
top-left, top-right, bottom-right, bottom-left (``quadtrack.state.feature_layout``, from which the
servo's virtual points come too).  ArUco marker ``k`` (DICT_4X4_50, id k) has its
centre on feature point k; the board faces -x (towards the robot).
"""

from __future__ import annotations

import numpy as np

from quadtrack.sim.world_config import WorldConfig
from quadtrack.state import feature_layout

ARUCO_DICTIONARY = "DICT_4X4_50"
TEXTURE_FILE = "target_face.png"


def feature_offsets(world: WorldConfig) -> np.ndarray:
    """Feature points (marker centres) relative to the grasp point in T (m), (4, 3)."""
    return feature_layout(world.feature_side, world.feature_drop)


def bbox_feature_offsets(world: WorldConfig) -> np.ndarray:
    """Feature points of the bounding-box path relative to the grasp point in T (m), (4, 3): the
    corners of the board's face (the object's outline the detector boxes), in the layout's order."""
    return feature_layout(board_side(world), world.feature_drop)


def servo_feature_offsets(world: WorldConfig, detector: str) -> np.ndarray:
    """The layout (4, 3) (m) the servo's virtual points take for ``detector`` (``"markers"``: the
    marker centres, ``"bbox"``: the board's corners), from the same fields the board is drawn from."""
    return bbox_feature_offsets(world) if detector == "bbox" else feature_offsets(world)


def marker_corner_offsets(world: WorldConfig) -> np.ndarray:
    """Corners of each marker relative to the grasp point in T (m), (4 markers, 4 corners, 3).

    Corners are in OpenCV ArUco order (top-left, top-right, bottom-right, bottom-left of the marker
    image), which seen from the robot (-x side) is +y/+z, -y/+z, -y/-z, +y/-z.
    """
    s = 0.5 * world.marker_side
    corner = np.array([[0.0, s, s], [0.0, -s, s], [0.0, -s, -s], [0.0, s, -s]])
    return feature_offsets(world)[:, None, :] + corner[None, :, :]


def board_side(world: WorldConfig) -> float:
    """Side of the square white board that carries the four markers (m)."""
    return world.feature_side + world.marker_side + 2 * world.marker_margin


def _pixels_per_metre(world: WorldConfig) -> float:
    return world.marker_texture_px / world.marker_side


def marker_board_image(world: WorldConfig) -> np.ndarray:
    """RGB image (n, n, 3) uint8 of the board: white, with ArUco ids 0..3 centred on the features.

    Image columns run along -y of T and rows along -z, i.e. the image is what the robot sees.
    """
    import cv2

    ppm = _pixels_per_metre(world)
    n = int(round(board_side(world) * ppm))
    img = np.full((n, n), 255, np.uint8)
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, ARUCO_DICTIONARY))
    side_px = world.marker_texture_px
    centre_z = -world.feature_drop
    for k, (_, y, z) in enumerate(feature_offsets(world)):
        marker = cv2.aruco.generateImageMarker(dictionary, k, side_px, borderBits=1)
        u0 = int(round((0.5 * board_side(world) - y) * ppm - 0.5 * side_px))
        v0 = int(round((0.5 * board_side(world) - (z - centre_z)) * ppm - 0.5 * side_px))
        img[v0:v0 + side_px, u0:u0 + side_px] = marker
    return np.repeat(img[:, :, None], 3, axis=2)


def household_box_image(world: WorldConfig, size_px: int = 512) -> np.ndarray:
    """RGB image (n, n, 3) uint8 of a cereal-box-like front face (colour blocks, stripes, a label)."""
    import cv2

    img = np.zeros((size_px, size_px, 3), np.uint8)
    img[:] = (200, 40, 30)
    cv2.rectangle(img, (30, 40), (size_px - 30, size_px // 3), (250, 210, 40), thickness=-1)
    for i in range(6):
        y = size_px // 2 + i * 30
        cv2.line(img, (20, y), (size_px - 20, y + 20), (255, 255, 255), 6)
    cv2.circle(img, (size_px // 2, int(size_px * 0.8)), size_px // 8, (40, 120, 220), thickness=-1)
    cv2.putText(img, "CEREAL", (50, size_px // 4 + 20), cv2.FONT_HERSHEY_SIMPLEX, 2.2, (120, 20, 20), 6)
    return img


def face_png(world: WorldConfig) -> bytes:
    """The PNG bytes of the target's front-face texture for ``world.target_kind``."""
    import cv2

    img = marker_board_image(world) if world.target_kind == "markers" else household_box_image(world)
    ok, buf = cv2.imencode(".png", img[:, :, ::-1])
    if not ok:  # pragma: no cover - OpenCV failure
        raise RuntimeError("OpenCV could not encode the target texture")
    return buf.tobytes()


def add_target(spec, world: WorldConfig, start: np.ndarray) -> None:
    """Add the target to ``spec``: mocap body ``target`` (the board, its face texture, a pole, site
    ``grasp_point``), free body ``target_object`` (the graspable box) and the weld ``target_hold``
    between them.

    Args:
        start: initial grasp point in the world (m), (3,).
    """
    from quadtrack.geometry import matrix_to_quat
    from quadtrack.mujoco_runtime import import_mujoco

    mj = import_mujoco()
    start = np.asarray(start, dtype=float)
    B = board_side(world)
    drop = world.feature_drop
    # A plane's texture lies in its local x-y with the normal +z: local x -> T -y (image columns),
    # local y -> T +z (image rows upwards), normal -> T -x (towards the robot).
    R_T_plane = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    pole_top = -drop - 0.5 * B
    pole_len = max(start[2] + pole_top, 0.01)
    spec.assets[TEXTURE_FILE] = face_png(world)
    spec.add_texture(name="target_face", type=mj.mjtTexture.mjTEXTURE_2D, file=TEXTURE_FILE)
    face = spec.add_material(name="target_face", texrepeat=(1, 1), texuniform=False)
    face.textures[mj.mjtTextureRole.mjTEXROLE_RGB] = "target_face"
    box, off = mj.mjtGeom.mjGEOM_BOX, dict(contype=0, conaffinity=0)
    half = 0.5 * B
    carrier = spec.worldbody.add_body(name="target", mocap=True, pos=start)
    carrier.add_geom(name="target_face", type=mj.mjtGeom.mjGEOM_PLANE, pos=(0, 0, -drop),
                     quat=matrix_to_quat(R_T_plane), size=(half, half, 0.1), material="target_face", **off)
    if world.target_kind == "markers":
        carrier.add_geom(name="target_backing", type=box, pos=(0.006, 0, -drop), size=(0.005, half, half),
                         rgba=(0.3, 0.3, 0.3, 1), **off)
    else:
        carrier.add_geom(name="target_backing", type=box, pos=(0.038, 0, -drop), size=(0.035, half, half),
                         rgba=(0.78, 0.16, 0.12, 1), **off)
    carrier.add_geom(name="target_pole", type=mj.mjtGeom.mjGEOM_CYLINDER, pos=(0.03, 0, pole_top - 0.5 * pole_len),
                     size=(0.012, 0.5 * pole_len, 0), rgba=(0.5, 0.5, 0.5, 1), **off)
    carrier.add_site(name="grasp_point", size=(0.005, 0.005, 0.005), rgba=(0, 1, 0, 1))
    obj = spec.worldbody.add_body(name="target_object", pos=start)
    obj.add_freejoint(name="target_object_free")
    obj.add_geom(name="target_object_geom", type=box, size=0.5 * np.asarray(world.object_size), mass=0.05,
                 rgba=(0.1, 0.55, 0.2, 1), contype=2, conaffinity=3, friction=(1.5, 0.02, 0.001), condim=4)
    weld = spec.add_equality(name="target_hold", type=mj.mjtEq.mjEQ_WELD, objtype=mj.mjtObj.mjOBJ_BODY, name1="target",
                      name2="target_object", solref=(0.005, 1))
    # no anchor and no relative pose given: the weld holds the pose the two bodies have at qpos0;
    # torque scale 1 (an MjSpec equality starts with a connect's anchor, not a weld's defaults)
    weld.data = np.array([0.0] * 10 + [1.0, 0.0])
