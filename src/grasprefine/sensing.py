"""A model of a real RGB-D camera's depth: what the labeller sees instead of the renderer's exact depth.

Only the labeller's input goes through it; the simulator's geometry never does. The model, applied in this
order to a depth image in metres along the optical axis:

1. **Axial noise** growing with the square of depth, as in stereo and structured-light cameras. For an active
   stereo camera the RMS depth error is ``z² · s / (f · b)``, with ``s`` the sub-pixel RMS of the disparity
   match, ``f`` the focal length in pixels and ``b`` the baseline (Intel RealSense D400 series: "Tuning depth
   cameras for best performance", Grunnet-Jepsen et al., Intel white paper 2019, and the D400 datasheet). The
   Kinect shows the same law (Khoshelham & Elberink, Sensors 2012: σ_z ∝ z², 4 cm at 5 m; Nguyen, Izadi &
   Lovell, 3DIMPVT 2012: σ_z = 1.2 mm + 1.9 mm·(z − 0.4 m)²). The default is a D435 at 848 × 480 (87° wide,
   f ≈ 447 px, b = 50 mm) with s = 0.1 px: σ_z ≈ 2.2 mm at 0.7 m.
2. **Quantisation** to the depth unit of a 16-bit PNG in millimetres (the D400 default depth unit, 1 mm).
3. **Missing pixels at depth edges**: the occlusion shadow of a stereo pair (surface seen by one imager and not
   the other; a band ``f · b · (1/z_near − 1/z_far)`` pixels wide beside each step, on the side away from the
   second imager) and, with probability ``edge_dropout``, pixels next to a depth step (failed matches on
   mixed windows; Nguyen et al. 2012 and the D400 datasheet both report invalid pixels along object edges).
   Missing pixels are NaN, as :func:`grasprefine.labeling.capture.load_capture` reads a camera's 0.

Randomness comes only from the ``numpy.random.Generator`` passed in: the same seed gives the same image.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from grasprefine.types import CameraModel


@dataclass(frozen=True)
class DepthSensorConfig:
    """The depth-sensor model (see the module docstring for the sources). Off in the ``paper`` world.

    Attributes:
        enabled: apply the model; False passes depth through unchanged (the ``paper`` world).
        baseline_m: stereo baseline, metres (D435: 50 mm).
        focal_px: the sensor's own focal length, pixels, at its native resolution (D435 at 848 px, 87°: 447).
        subpixel_rms: RMS error of the disparity match, pixels (Intel: about 0.05–0.1 on textured scenes).
        occlusion_shadow: drop the pixels one imager sees and the other does not (the stereo shadow).
        quantisation_m: depth unit, metres (1 mm: a 16-bit PNG in millimetres); 0 disables.
        edge_jump_m: a depth step larger than this between neighbouring pixels is an edge, metres.
        edge_dropout: probability that a pixel next to an edge is missing.
        random_dropout: probability that any other pixel is missing.
    """

    enabled: bool = False
    baseline_m: float = 0.050
    focal_px: float = 447.0
    subpixel_rms: float = 0.1
    occlusion_shadow: bool = True
    quantisation_m: float = 0.001
    edge_jump_m: float = 0.005
    edge_dropout: float = 0.5
    random_dropout: float = 0.001

    def __post_init__(self) -> None:
        for name in ("baseline_m", "focal_px"):
            if getattr(self, name) <= 0:
                raise ValueError(f"DepthSensorConfig.{name} must be positive, got {getattr(self, name)}")
        for name in ("subpixel_rms", "quantisation_m", "edge_jump_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"DepthSensorConfig.{name} must be non-negative, got {getattr(self, name)}")
        for name in ("edge_dropout", "random_dropout"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"DepthSensorConfig.{name} must be a probability, got {getattr(self, name)}")

    @staticmethod
    def ideal() -> DepthSensorConfig:
        """Exact depth (the model off)."""
        return DepthSensorConfig(enabled=False)

    @staticmethod
    def realistic() -> DepthSensorConfig:
        """The documented D435-like camera, on."""
        return DepthSensorConfig(enabled=True)

    def sigma_m(self, depth_m: np.ndarray | float) -> np.ndarray | float:
        """RMS axial noise at ``depth_m``, metres: ``z² · subpixel_rms / (focal_px · baseline_m)``."""
        return np.square(depth_m) * self.subpixel_rms / (self.focal_px * self.baseline_m)

    def without_dropout(self) -> DepthSensorConfig:
        """The same sensor with every pixel valid (noise and quantisation only)."""
        return replace(self, occlusion_shadow=False, edge_dropout=0.0, random_dropout=0.0)


def apply_depth_sensor(
    depth: np.ndarray, camera: CameraModel, config: DepthSensorConfig, rng: np.random.Generator
) -> np.ndarray:
    """What the modelled camera reports for the exact ``depth`` (H, W) in metres: float32, NaN where missing.

    ``camera`` gives the image's focal length, which sets the width of the occlusion shadow in pixels. With
    ``config.enabled`` False the input is returned unchanged (as float32) and ``rng`` is not used.
    """
    exact = np.asarray(depth, dtype=np.float64)
    if not config.enabled:
        return exact.astype(np.float32)
    noisy = exact + rng.standard_normal(exact.shape) * config.sigma_m(exact)
    missing = ~np.isfinite(exact)
    if config.occlusion_shadow:
        missing |= occlusion_shadow(exact, camera.fx * config.baseline_m)
    if config.quantisation_m > 0:
        noisy = np.round(noisy / config.quantisation_m) * config.quantisation_m
    edges = depth_edges(exact, config.edge_jump_m)
    missing |= edges & (rng.random(exact.shape) < config.edge_dropout)
    missing |= ~edges & (rng.random(exact.shape) < config.random_dropout)
    return np.where(missing, np.nan, noisy).astype(np.float32)


def depth_edges(depth: np.ndarray, jump_m: float) -> np.ndarray:
    """(H, W) bool: pixels whose depth differs from a 4-neighbour's by more than ``jump_m`` metres."""
    edges = np.zeros(depth.shape, dtype=bool)
    for axis in (0, 1):
        step = np.abs(np.diff(depth, axis=axis)) > jump_m
        lower = [slice(None), slice(None)]
        upper = [slice(None), slice(None)]
        lower[axis], upper[axis] = slice(0, -1), slice(1, None)
        edges[tuple(lower)] |= step
        edges[tuple(upper)] |= step
    return edges


def occlusion_shadow(depth: np.ndarray, focal_baseline_px_m: float) -> np.ndarray:
    """(H, W) bool: pixels the second imager of a horizontal stereo pair cannot see.

    The second imager sits ``baseline`` to the right (+column). A pixel at depth z has disparity
    ``d = f·b / z`` pixels; the pixel at column u is hidden when a nearer pixel at column u + s (s > 0) has a
    disparity more than s pixels larger (it shifts over u in the second image).

    Args:
        depth: (H, W) metres.
        focal_baseline_px_m: focal length in this image's pixels times the baseline in metres.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = np.where(np.isfinite(depth) & (depth > 0), focal_baseline_px_m / depth, 0.0)
    reach = int(np.ceil(np.ptp(disparity))) if disparity.size else 0
    hidden = np.zeros(depth.shape, dtype=bool)
    for shift in range(1, min(reach, depth.shape[1] - 1) + 1):
        hidden[:, :-shift] |= disparity[:, shift:] - disparity[:, :-shift] > shift
    return hidden
