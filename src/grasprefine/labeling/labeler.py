"""The geometric 2D-keypoint grasp labeller (after Sabzejou et al., 2023), reading only the overhead image.

1. Segment the object from depth (table plane removed), trace its outer contour and holes, simplify them
   (``approxPolyDP``, ε = 0.8 % of the perimeter).
2. Medial axis of the simplified shape with the inscribed radius at each point; keypoints = junctions, ends
   and samples every ≈ 15 px along branches, each with its inscribed circle.
3. For each keypoint circle, pair contour points near the circle on opposite sides (180° ± 75° apart seen
   from the centre), each on a straight stretch of contour, the grasp line within ±15° of the contour normal
   at both contacts.
4. Keep pairs the gripper can take: opening = contact distance + margin ≤ the maximum opening in pixels at the
   object's depth; finger footprints clear of the object outside the contacts; the grasp line on the object.
5. Output every surviving candidate ``(x, y, θ, w)`` with its features, de-duplicated by rectangle IoU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasprefine.geometry import min_caliper_width, rect_iou
from grasprefine.labeling.config import LabelerConfig
from grasprefine.labeling.contour import Boundary, trace_boundary
from grasprefine.labeling.segment import segment_object
from grasprefine.labeling.skeleton import Keypoints, find_keypoints
from grasprefine.types import CameraModel, GraspRect

_SHORTLIST_PER_BIN = 16
"""Per keypoint and direction bin, only the cheapest pairs are checked against the gripper's footprint."""


@dataclass(frozen=True)
class JawGeometry:
    """The gripper as the labeller sees it, in pixels at the object's depth.

    Attributes:
        max_opening_px: largest jaw opening, pixels.
        pad_thickness_px: finger pad thickness along the closing axis, pixels.
        pad_width_px: finger pad width across the closing axis (the rectangle's jaw size), pixels.
    """

    max_opening_px: float
    pad_thickness_px: float
    pad_width_px: float

    @staticmethod
    def from_metres(
        camera: CameraModel, depth_m: float, max_opening_m: float, pad_thickness_m: float, pad_width_m: float
    ) -> JawGeometry:
        """Convert gripper dimensions (metres) to pixels on a plane ``depth_m`` from the camera."""
        to_px = camera.fx / depth_m
        return JawGeometry(max_opening_m * to_px, pad_thickness_m * to_px, pad_width_m * to_px)


@dataclass(frozen=True)
class Candidate:
    """A proposed grasp and the geometry that justified it.

    Attributes:
        rect: the grasp rectangle.
        keypoint: the keypoint whose circle produced it (column, row).
        keypoint_kind: ``junction``, ``end`` or ``branch``.
        keypoint_radius_px: inscribed radius at the keypoint, pixels.
        contacts: the two contour contacts ((column, row), (column, row)).
        contact_distance_px: distance between the contacts, pixels.
        normal_deviation_deg: the larger angle between the grasp line and the contour normals at the contacts.
        opposite_angle_deg: angle between the two contacts seen from the keypoint, degrees.
        cost: ranking cost, lower is better: normal deviation (degrees) plus the offset of the grasp centre from
            the keypoint (pixels at the reference resolution).
    """

    rect: GraspRect
    keypoint: tuple[float, float]
    keypoint_kind: str
    keypoint_radius_px: float
    contacts: tuple[tuple[float, float], tuple[float, float]]
    contact_distance_px: float
    normal_deviation_deg: float
    opposite_angle_deg: float
    cost: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``{"rect": [x, y, θ, w], ...features}``."""
        return {
            "rect": [round(v, 3) for v in self.rect.as_tuple()],
            "keypoint": [round(v, 2) for v in self.keypoint],
            "keypoint_kind": self.keypoint_kind,
            "keypoint_radius_px": round(self.keypoint_radius_px, 2),
            "contacts": [[round(v, 2) for v in c] for c in self.contacts],
            "contact_distance_px": round(self.contact_distance_px, 2),
            "normal_deviation_deg": round(self.normal_deviation_deg, 2),
            "opposite_angle_deg": round(self.opposite_angle_deg, 2),
            "cost": round(self.cost, 3),
        }


@dataclass(frozen=True)
class LabelResult:
    """The labeller's output for one image.

    Attributes:
        candidates: de-duplicated candidates, lowest cost (most antipodal, best centred) first.
        reason: why there are none (empty string when there are candidates).
        mask: the segmented object mask.
        boundary: the simplified contours, or None.
        keypoints: the skeleton keypoints, or None.
        jaw: the gripper geometry in pixels used for the checks.
    """

    candidates: list[Candidate]
    reason: str
    mask: np.ndarray
    boundary: Boundary | None = field(default=None, repr=False)
    keypoints: Keypoints | None = field(default=None, repr=False)
    jaw: JawGeometry | None = None


def label_image(
    depth: np.ndarray,
    camera: CameraModel,
    max_opening_m: float,
    pad_size_m: tuple[float, float, float],
    config: LabelerConfig | None = None,
) -> LabelResult:
    """Label an overhead depth image: segment the object, convert the gripper to pixels at its top, label.

    Args:
        depth: (H, W) depth image in metres along the optical axis.
        camera: the camera that took it.
        max_opening_m: the gripper's largest opening, metres.
        pad_size_m: pad thickness (along the closing axis), width and height, metres.
        config: labeller settings.
    """
    config = config or LabelerConfig()
    segmentation = segment_object(depth, camera, config)
    if not segmentation.mask.any():
        return LabelResult([], "no object found above the table", segmentation.mask)
    top_depth = float(np.nanmin(depth[segmentation.mask]))
    jaw = JawGeometry.from_metres(camera, top_depth, max_opening_m, pad_size_m[0], pad_size_m[1])
    return label_mask(segmentation.mask, jaw, config)


def label_mask(mask: np.ndarray, jaw: JawGeometry, config: LabelerConfig | None = None) -> LabelResult:
    """Label a binary object mask (True on the object) for a gripper of the given pixel geometry."""
    config = config or LabelerConfig()
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return LabelResult([], "empty mask: no object in the image", mask, jaw=jaw)
    if mask.all():
        return LabelResult([], "the object fills the whole image: no contour to grasp", mask, jaw=jaw)
    boundary = trace_boundary(mask, config)
    if boundary is None or len(boundary.points) == 0:
        return LabelResult([], "no contour with straight stretches", mask, boundary, jaw=jaw)
    keypoints = find_keypoints(boundary.shape, config)
    if len(keypoints.centres) == 0:
        return LabelResult([], "no skeleton keypoints (shape too thin)", mask, boundary, keypoints, jaw)
    raw = [
        c for k in range(len(keypoints.centres)) for c in _pairs_at_keypoint(k, keypoints, boundary, mask, jaw, config)
    ]
    if not raw:
        return LabelResult([], _no_pair_reason(boundary, jaw), mask, boundary, keypoints, jaw)
    candidates = _deduplicate(raw, jaw.pad_width_px, config.dedup_iou)
    return LabelResult(candidates, "", mask, boundary, keypoints, jaw)


def _pairs_at_keypoint(
    index: int, keypoints: Keypoints, boundary: Boundary, mask: np.ndarray, jaw: JawGeometry, config: LabelerConfig
) -> list[Candidate]:
    """The best near-antipodal contact pair per direction bin on one keypoint's circle, after the gripper checks."""
    scale = config.scale(mask.shape[1])
    centre, radius = keypoints.centres[index], float(keypoints.radii[index])
    offsets = boundary.points - centre
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    tolerance = config.circle_tolerance_px * scale
    near = np.flatnonzero(
        (distance >= radius - tolerance) & (distance <= radius * (1 + config.circle_band) + tolerance)
    )
    if len(near) < 2:
        return []
    first, second = np.triu_indices(len(near), k=1)
    i, j = near[first], near[second]
    # Necessary conditions, cheap to test on every pair: normals within twice the tolerance of opposite,
    # contacts closer than the largest opening.
    normals, points = boundary.normals, boundary.points
    opposed = np.einsum("ij,ij->i", normals[i], normals[j]) <= -math.cos(
        math.radians(2 * config.antipodal_tolerance_deg)
    )
    i, j = i[opposed], j[opposed]
    gap = points[j] - points[i]
    reachable = np.einsum("ij,ij->i", gap, gap) <= jaw.max_opening_px**2
    i, j = i[reachable], j[reachable]
    p1, p2 = points[i], points[j]
    n1, n2 = normals[i], normals[j]
    # Seen from the centre, the contacts lie 180° ± tolerance apart.
    cos_opposite = np.einsum("ij,ij->i", offsets[i], offsets[j]) / (distance[i] * distance[j])
    opposite = cos_opposite <= math.cos(math.radians(180.0 - config.opposite_tolerance_deg))
    line = p2 - p1
    length = np.hypot(line[:, 0], line[:, 1])
    axis = line / np.maximum(length, 1e-9)[:, None]
    # Antipodal: the outward normal at p1 points away from p2, the one at p2 away from p1.
    dev1 = np.degrees(np.arccos(np.clip(-np.einsum("ij,ij->i", axis, n1), -1, 1)))
    dev2 = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", axis, n2), -1, 1)))
    deviation = np.maximum(dev1, dev2)
    opening = length + config.opening_margin_px * scale
    keep = opposite & (deviation <= config.antipodal_tolerance_deg) & (opening <= jaw.max_opening_px + 2 * tolerance)
    if not keep.any():
        return []
    keep = np.flatnonzero(keep)
    theta = np.degrees(np.arctan2(-axis[keep, 1], axis[keep, 0]))  # counter-clockwise on screen
    bins = np.floor(((theta + 90.0) % 180.0) / config.direction_bin_deg).astype(int)
    # Most antipodal first; among equals (contacts on parallel edges) the pair centred on the keypoint.
    offset = np.hypot(*((p1[keep] + p2[keep]) / 2.0 - centre).T)
    cost = deviation[keep] + offset / scale
    order = np.lexsort((cost, bins))
    rank_in_bin = np.arange(len(order)) - np.searchsorted(bins[order], bins[order])
    shortlist = order[rank_in_bin < _SHORTLIST_PER_BIN]
    k = keep[shortlist]
    # The jaws close along the grasp line: measure the silhouette along it (the simplified polygon cuts
    # corners of curved outlines by a pixel or two), then check the gripper against the measured contacts.
    c1, c2, on_object = _silhouette_contacts((p1[k] + p2[k]) / 2.0, axis[k], mask, jaw.max_opening_px)
    width = np.hypot(*(c2 - c1).T)
    margin = config.opening_margin_px * scale
    passes = on_object & (width + margin <= jaw.max_opening_px)
    passes &= _inside_fraction(c1, c2, mask) >= config.min_inside_fraction
    passes &= _footprints_clear(c1, c2, axis[k], mask, jaw, margin, config)
    best: dict[int, int] = {}
    for row in np.flatnonzero(passes):  # in bin order, cheapest first within each bin
        best.setdefault(int(bins[shortlist[row]]), int(row))
    candidates = []
    for row in sorted(best.values()):
        position = shortlist[row]
        middle = (c1[row] + c2[row]) / 2.0
        candidates.append(
            Candidate(
                rect=GraspRect(float(middle[0]), float(middle[1]), float(theta[position]), float(width[row] + margin)),
                keypoint=(float(centre[0]), float(centre[1])),
                keypoint_kind=str(keypoints.kinds[index]),
                keypoint_radius_px=radius,
                contacts=(tuple(map(float, c1[row])), tuple(map(float, c2[row]))),
                contact_distance_px=float(width[row]),
                normal_deviation_deg=float(deviation[keep[position]]),
                opposite_angle_deg=float(np.degrees(np.arccos(np.clip(cos_opposite[keep[position]], -1, 1)))),
                cost=float(cost[position]),
            )
        )
    return candidates


def _lookup(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Mask value at points (column, row); points outside the image count as object (unknown, not clear)."""
    cols = np.floor(points[..., 0]).astype(int)
    rows = np.floor(points[..., 1]).astype(int)
    inside = (cols >= 0) & (cols < mask.shape[1]) & (rows >= 0) & (rows < mask.shape[0])
    values = np.ones(cols.shape, dtype=bool)
    values[inside] = mask[rows[inside], cols[inside]]
    return values


def _silhouette_contacts(
    middle: np.ndarray, axis: np.ndarray, mask: np.ndarray, reach: float, step: float = 0.25
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the line through ``middle`` along ±``axis`` first leaves the object, on each side.

    Returns the two contacts (n, 2) and whether ``middle`` is on the object at all.
    """
    t = np.arange(0.0, reach / 2.0 + step, step)
    exits = []
    for sign in (-1.0, 1.0):
        points = middle[:, None, :] + sign * t[None, :, None] * axis[:, None, :]
        cols, rows = np.floor(points[..., 0]).astype(int), np.floor(points[..., 1]).astype(int)
        inside = (cols >= 0) & (cols < mask.shape[1]) & (rows >= 0) & (rows < mask.shape[0])
        on = np.zeros(cols.shape, dtype=bool)
        on[inside] = mask[rows[inside], cols[inside]]
        first_off = np.where((~on).any(axis=1), np.argmax(~on, axis=1), len(t) - 1)
        exit_t = np.maximum(t[first_off] - step / 2.0, 0.0)
        exits.append((middle + sign * exit_t[:, None] * axis, on[:, 0]))
    (c1, on_middle), (c2, _) = exits
    return c1, c2, on_middle


def _inside_fraction(p1: np.ndarray, p2: np.ndarray, mask: np.ndarray, samples: int = 11) -> np.ndarray:
    """Fraction of the segment p1–p2 (ends excluded) on the object, and 0 where its midpoint is off it."""
    t = np.linspace(0.0, 1.0, samples + 2)[1:-1]
    points = p1[:, None, :] + t[None, :, None] * (p2 - p1)[:, None, :]
    on_object = _lookup(mask, points)
    fraction = on_object.mean(axis=1)
    return np.where(on_object[:, samples // 2], fraction, 0.0)


def _footprints_clear(
    p1: np.ndarray,
    p2: np.ndarray,
    axis: np.ndarray,
    mask: np.ndarray,
    jaw: JawGeometry,
    margin: float,
    config: LabelerConfig,
) -> np.ndarray:
    """Whether both finger footprints at the open position are clear of the object.

    A footprint is the pad (thickness along the axis, width across) placed half the margin beyond its
    contact; it may overlap the object by at most ``max_footprint_overlap`` of its area.
    """
    across = np.stack([-axis[:, 1], axis[:, 0]], axis=1)
    along = np.linspace(margin / 2.0, margin / 2.0 + jaw.pad_thickness_px, 4)
    side = np.linspace(-jaw.pad_width_px / 2.0, jaw.pad_width_px / 2.0, 7)
    grid_along, grid_side = np.meshgrid(along, side, indexing="ij")
    grid_along, grid_side = grid_along.ravel(), grid_side.ravel()
    clear = np.ones(len(p1), dtype=bool)
    for contact, outward in ((p1, -axis), (p2, axis)):
        points = (
            contact[:, None, :]
            + grid_along[None, :, None] * outward[:, None, :]
            + grid_side[None, :, None] * across[:, None, :]
        )
        clear &= _lookup(mask, points).mean(axis=1) <= config.max_footprint_overlap
    return clear


def _deduplicate(candidates: list[Candidate], jaw_px: float, threshold: float) -> list[Candidate]:
    """Greedy non-maximum suppression by rectangle IoU, lowest cost first."""
    ordered = sorted(candidates, key=lambda c: (c.cost, c.rect.as_tuple()))
    kept: list[Candidate] = []
    for candidate in ordered:
        rect = candidate.rect
        # Rectangles whose centres are farther apart than their half-diagonals sum cannot overlap.
        reach = math.hypot(rect.w, jaw_px) / 2.0
        if all(
            math.hypot(rect.x - other.rect.x, rect.y - other.rect.y) > reach + math.hypot(other.rect.w, jaw_px) / 2.0
            or rect_iou(rect, other.rect, jaw_px) <= threshold
            for other in kept
        ):
            kept.append(candidate)
    return kept


def _no_pair_reason(boundary: Boundary, jaw: JawGeometry) -> str:
    narrowest, _ = min_caliper_width(boundary.polygons[0])
    if narrowest > jaw.max_opening_px:
        return (
            f"wider than the gripper in every direction: narrowest width {narrowest:.0f} px, "
            f"the gripper opens {jaw.max_opening_px:.0f} px"
        )
    return "no near-antipodal contact pair passed the gripper checks"
