"""A user's own RGB-D capture: a depth image from a real camera and its intrinsics, for the same labeller.

Depth files:

* ``.png``: 16-bit single-channel, in millimetres (or ``depth_scale`` metres per unit from the camera file);
  0 means "no reading" (RealSense, Kinect and ROS ``16UC1`` convention);
* ``.npy``: a 2-D float array in metres; 0, negative or non-finite means "no reading".

Missing readings become NaN, which the labeller repairs (:mod:`grasprefine.labeling.segment`).

Camera file (JSON): ``fx``, ``fy``, ``cx``, ``cy`` in pixels as OpenCV, ROS ``camera_info`` and the RealSense
SDK give them (pixel centres at integer coordinates; converted here to this project's image-corner origin by
adding half a pixel, unless ``"pixel_origin": "corner"`` says they already use this project's convention, as
the ``camera.json`` of ``grasprefine render`` does); optional ``width`` and ``height`` (checked against the
image) and ``depth_scale``; and
where the camera is, either ``height_m`` (metres above the table, looking straight down, image columns along
world +x) or ``pose`` (4×4 camera-to-world transform, row-major, OpenCV camera axes: X right, Y down, Z along
the optical axis).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grasprefine.geometry import pixels_to_metres
from grasprefine.labeling.candidate import Candidate
from grasprefine.types import CameraModel, GraspRefineError

PNG_DEPTH_SCALE = 0.001
"""Metres per unit of a 16-bit depth PNG unless the camera file says otherwise (millimetres)."""

MAX_DEPTH_M = 20.0
"""Depth readings beyond this (metres) suggest a file in millimetres read as metres."""


class CaptureError(GraspRefineError):
    """A capture file cannot be used; the message names the file and the problem."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


@dataclass(frozen=True)
class Capture:
    """A depth image from a real camera with its camera model.

    Attributes:
        depth_m: (H, W) float32 depth along the optical axis, metres; NaN where the camera gave no reading.
        camera: intrinsics (image-corner origin) and the camera's position in the world, metres.
        pose: 4×4 camera-to-world transform (OpenCV camera axes), metres.
        source: the depth file it was read from (None: made in memory), named in errors about it.
    """

    depth_m: np.ndarray
    camera: CameraModel
    pose: np.ndarray
    source: Path | None = None


@dataclass(frozen=True)
class CameraFrameGrasp:
    """A candidate expressed in the camera frame (OpenCV axes: X right, Y down, Z along the optical axis).

    Attributes:
        centre_m: grasp centre on the object's surface, metres (depth: median valid reading near the centre).
        closing_axis: unit vector of the jaws' closing axis, in the image plane.
        opening_m: jaw opening at the grasp depth, metres.
        centre_world_m: the centre in the world frame (through the capture's pose), metres.
    """

    centre_m: tuple[float, float, float]
    closing_axis: tuple[float, float, float]
    opening_m: float
    centre_world_m: tuple[float, float, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, millimetre precision."""
        return {
            "centre_m": [round(v, 4) for v in self.centre_m],
            "closing_axis": [round(v, 4) for v in self.closing_axis],
            "opening_m": round(self.opening_m, 4),
            "centre_world_m": [round(v, 4) for v in self.centre_world_m],
        }


PIXEL_ORIGINS = {"centre": 0.5, "corner": 0.0}
"""Pixels added to a camera file's ``cx``, ``cy`` by its ``pixel_origin``: OpenCV's (integer pixel centres, the
default) or this project's (integer pixel corners)."""


def load_capture(depth_path: str | Path, camera_path: str | Path) -> Capture:
    """Read a depth image (16-bit PNG in millimetres, or ``.npy`` in metres) and its camera file (JSON).

    Raises:
        CaptureError: a missing or unreadable file, a wrong image type, missing or non-positive intrinsics,
            an image size that disagrees with the camera file, no camera position, or depth in the wrong unit.
    """
    depth_path, camera_path = Path(depth_path).expanduser(), Path(camera_path).expanduser()
    settings = _read_camera_file(camera_path)
    if not depth_path.is_file():
        raise CaptureError(depth_path, "no such depth file")
    return capture_from(depth_path.read_bytes(), depth_path.suffix, settings, depth_path, camera_path)


def capture_from(depth: bytes, kind: str, settings: Any, depth_name: Path, camera_name: Path) -> Capture:
    """A capture from the bytes of a depth file (``kind`` ``.png`` or ``.npy``) and a camera file's parsed
    JSON, as :func:`load_capture` reads them; errors name ``depth_name`` or ``camera_name`` (a file, or the
    field of a request that carried it).

    Raises:
        CaptureError: as :func:`load_capture`.
    """
    settings = _check_camera_settings(camera_name, settings)
    depth_m = _decode_depth(depth, kind, depth_name, float(settings.get("depth_scale", PNG_DEPTH_SCALE)))
    height, width = depth_m.shape
    for key, size in (("width", width), ("height", height)):
        if key in settings and int(settings[key]) != size:
            raise CaptureError(camera_name, f"{key} {settings[key]} differs from the depth image's {size} pixels")
    pose = _pose(camera_name, settings)
    origin = settings.get("pixel_origin", "centre")
    if not isinstance(origin, str) or origin not in PIXEL_ORIGINS:
        raise CaptureError(camera_name, f"pixel_origin must be one of {', '.join(PIXEL_ORIGINS)}, got {origin!r}")
    camera = CameraModel(
        width,
        height,
        float(settings["fx"]),
        float(settings["fy"]),
        float(settings["cx"]) + PIXEL_ORIGINS[origin],
        float(settings["cy"]) + PIXEL_ORIGINS[origin],
        tuple(float(v) for v in pose[:3, 3]),
    )
    return Capture(depth_m, camera, pose, depth_name)


def surface_point(capture: Capture, x: float, y: float, window_px: int = 5) -> np.ndarray:
    """The camera-frame point (metres) seen at image point (x, y): its depth the median of the valid readings
    within ``window_px`` pixels (noise and missing readings), the nearest valid reading when there is none."""
    camera = capture.camera
    depth = _depth_near(capture.depth_m, x, y, window_px)
    return np.array([(x - camera.cx) * depth / camera.fx, (y - camera.cy) * depth / camera.fy, depth])


def camera_frame_grasp(candidate: Candidate, capture: Capture, window_px: int = 5) -> CameraFrameGrasp:
    """The candidate's centre, closing axis and opening in the camera frame (and the centre in the world), the
    centre on the surface seen there (:func:`surface_point`)."""
    camera, rect = capture.camera, candidate.rect
    centre = surface_point(capture, rect.x, rect.y, window_px)
    theta = math.radians(rect.theta)
    axis = (math.cos(theta), -math.sin(theta), 0.0)  # counter-clockwise on screen: image rows grow downwards
    world = capture.pose[:3, :3] @ centre + capture.pose[:3, 3]
    return CameraFrameGrasp(
        tuple(float(v) for v in centre),
        axis,
        pixels_to_metres(camera, rect.w, float(centre[2])),
        tuple(float(v) for v in world),
    )


def capture_candidates(candidates: list[Candidate], capture: Capture) -> list[dict[str, Any]]:
    """JSON-ready candidates of a capture, in order: each :meth:`Candidate.to_dict` (pixels) with the key
    ``camera`` added, :meth:`CameraFrameGrasp.to_dict` (metres)."""
    return [{**c.to_dict(), "camera": camera_frame_grasp(c, capture).to_dict()} for c in candidates]


def load_extrinsics(path: str | Path) -> np.ndarray:
    """The 4×4 camera-to-robot transform (metres, row-major; OpenCV camera axes) from a JSON file holding the
    matrix itself or an object with the key ``camera_to_base``, as a hand-eye calibration writes it.

    Raises:
        CaptureError: a missing or unreadable file, or a matrix that is not a 4×4 rigid transform.
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise CaptureError(path, "no such extrinsics file")
    try:
        content = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CaptureError(path, f"cannot be read as JSON: {exc}") from exc
    if isinstance(content, dict):
        if "camera_to_base" not in content:
            raise CaptureError(path, "must hold a 4×4 matrix, or an object with the key camera_to_base")
        content = content["camera_to_base"]
    return rigid_transform(path, content, "the camera-to-robot transform")


def rigid_transform(path: Path, content: Any, what: str) -> np.ndarray:
    """``content`` as a 4×4 rigid transform (metres), or a CaptureError naming ``path`` (a file, or the field of
    a request) and ``what``."""
    try:
        pose = np.array(content, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CaptureError(path, f"{what} must be a 4×4 matrix of numbers: {exc}") from exc
    rotation = pose[:3, :3] if pose.shape == (4, 4) else None
    if (
        rotation is None
        or not np.isfinite(pose).all()
        or not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-4)
        or not np.isclose(np.linalg.det(rotation), 1.0, atol=1e-4)
        or not np.allclose(pose[3], [0, 0, 0, 1])
    ):
        raise CaptureError(path, f"{what} must be a 4×4 rigid transform (rotation and translation, row-major)")
    return pose


def _read_camera_file(path: Path) -> Any:
    if not path.is_file():
        raise CaptureError(path, "no such camera file")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CaptureError(path, f"cannot be read as JSON: {exc}") from exc


def _check_camera_settings(path: Path, settings: Any) -> dict[str, Any]:
    if not isinstance(settings, dict):
        raise CaptureError(path, "must hold a JSON object with fx, fy, cx, cy")
    missing = [k for k in ("fx", "fy", "cx", "cy") if k not in settings]
    if missing:
        raise CaptureError(path, f"lacks the intrinsics {', '.join(missing)} (pixels)")
    for key in ("fx", "fy", "cx", "cy", "depth_scale", "height_m", "width", "height"):
        if key in settings:
            value = settings[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise CaptureError(path, f"{key} must be a number, got {value!r}")
            if key != "cx" and key != "cy" and value <= 0:
                raise CaptureError(path, f"{key} must be positive, got {value}")
    return settings


def _pose(path: Path, settings: dict[str, Any]) -> np.ndarray:
    if "pose" in settings:
        return rigid_transform(path, settings["pose"], "pose")
    if "height_m" in settings:
        # Looking straight down: camera X = world +x, camera Y (image rows) = world -y, camera Z = world -z.
        return np.array([[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, float(settings["height_m"])], [0, 0, 0, 1]], float)
    raise CaptureError(path, "gives neither height_m (camera above the table, metres) nor pose (4×4)")


def _decode_depth(content: bytes, kind: str, path: Path, png_scale: float) -> np.ndarray:
    suffix = kind.lower()
    if suffix == ".png":
        import cv2

        raw = cv2.imdecode(np.frombuffer(content, dtype=np.uint8), cv2.IMREAD_UNCHANGED) if content else None
        if raw is None:
            raise CaptureError(path, "cannot be read as a PNG image")
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise CaptureError(path, f"must be a 16-bit single-channel depth PNG, got {raw.dtype} of shape {raw.shape}")
        depth = np.where(raw > 0, raw.astype(np.float64) * png_scale, np.nan)
    elif suffix == ".npy":
        try:
            raw = np.load(io.BytesIO(content), allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise CaptureError(path, f"cannot be read as a NumPy array: {exc}") from exc
        if not isinstance(raw, np.ndarray):
            raise CaptureError(path, "must be a single .npy array of depths in metres, not an archive")
        if raw.ndim != 2 or not np.issubdtype(raw.dtype, np.number):
            raise CaptureError(path, f"must be a 2-D array of depths in metres, got {raw.dtype} of shape {raw.shape}")
        depth = raw.astype(np.float64)
        depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    else:
        raise CaptureError(path, f"unsupported depth file type {suffix!r}; use a 16-bit .png (mm) or .npy (m)")
    valid = depth[np.isfinite(depth)]
    if valid.size == 0:
        raise CaptureError(path, "holds no valid depth reading")
    if np.median(valid) > MAX_DEPTH_M:
        raise CaptureError(path, f"median depth {np.median(valid):.0f} m: is it in millimetres? (.npy is metres)")
    return depth.astype(np.float32)


def _depth_near(depth: np.ndarray, x: float, y: float, window_px: int) -> float:
    col, row = math.floor(x), math.floor(y)
    patch = depth[max(row - window_px, 0) : row + window_px + 1, max(col - window_px, 0) : col + window_px + 1]
    valid = patch[np.isfinite(patch)]
    if valid.size:
        return float(np.median(valid))
    rows, cols = np.nonzero(np.isfinite(depth))
    nearest = int(np.argmin(np.hypot(rows - row, cols - col)))
    return float(depth[rows[nearest], cols[nearest]])
