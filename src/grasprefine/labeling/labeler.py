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

import numpy as np

from grasprefine.geometry import min_caliper_width, rect_iou
from grasprefine.labeling.candidate import STRICT, Candidate, JawGeometry
from grasprefine.labeling.checks import footprints_clear, inside_fraction, silhouette_contacts
from grasprefine.labeling.config import LabelerConfig
from grasprefine.labeling.contour import Boundary, trace_boundary
from grasprefine.labeling.fallback import fallback_candidates
from grasprefine.labeling.segment import Segmentation, segment_object
from grasprefine.labeling.skeleton import Keypoints, find_keypoints
from grasprefine.types import CameraModel, GraspRect

_SHORTLIST_PER_BIN = 16
"""Per keypoint and direction bin, only the cheapest pairs are checked against the gripper's footprint."""


@dataclass(frozen=True)
class LabelResult:
    """The labeller's output for one image.

    Attributes:
        candidates: de-duplicated candidates, lowest cost (most antipodal, best centred) first. Either all pass
            the published checks (provenance ``strict``) or, when none does and ``LabelerConfig.fallback`` is
            on, all are best-effort ones (provenance ``fallback``).
        reason: why the published checks gave no candidate (empty string when they gave some).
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

    @property
    def has_strict_candidates(self) -> bool:
        """Whether any candidate passed the published checks (False for the paper's "no geometric grasp")."""
        return any(c.provenance == STRICT for c in self.candidates)


def label_image(
    depth: np.ndarray,
    camera: CameraModel,
    max_opening_m: float,
    pad_size_m: tuple[float, float, float],
    config: LabelerConfig | None = None,
    segmentation: Segmentation | None = None,
) -> LabelResult:
    """Label an overhead depth image: segment the object, convert the gripper to pixels at its top, label.

    Args:
        depth: (H, W) depth image in metres along the optical axis.
        camera: the camera that took it.
        max_opening_m: the gripper's largest opening, metres.
        pad_size_m: pad thickness (along the closing axis), width and height, metres.
        config: labeller settings.
        segmentation: :func:`~grasprefine.labeling.segment.segment_object` of this depth, camera and config when
            the caller made it already (None: made here).
    """
    config = config or LabelerConfig()
    segmentation = segment_object(depth, camera, config) if segmentation is None else segmentation
    if not segmentation.mask.any():
        return LabelResult([], "no object found above the table", segmentation.mask)
    top_depth = float(np.nanmin(segmentation.depth[segmentation.mask]))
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
    keypoints = None
    if boundary is None or len(boundary.points) == 0:
        reason, raw = "no contour with straight stretches", []
    else:
        keypoints = find_keypoints(boundary.shape, config)
        raw = [
            c
            for k in range(len(keypoints.centres))
            for c in _pairs_at_keypoint(k, keypoints, boundary, mask, jaw, config)
        ]
        reason = "" if raw else "no skeleton keypoints (shape too thin)"
        if not raw and len(keypoints.centres):
            reason = _no_pair_reason(boundary, jaw)
    if raw:
        return LabelResult(_deduplicate(raw, jaw.pad_width_px, config.dedup_iou), "", mask, boundary, keypoints, jaw)
    if config.fallback:
        fallback = _deduplicate(fallback_candidates(mask, keypoints, jaw, config), jaw.pad_width_px, config.dedup_iou)
        return LabelResult(fallback[: config.fallback_max_candidates], reason, mask, boundary, keypoints, jaw)
    return LabelResult([], reason, mask, boundary, keypoints, jaw)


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
    c1, c2, on_object = silhouette_contacts((p1[k] + p2[k]) / 2.0, axis[k], mask, jaw.max_opening_px)
    width = np.hypot(*(c2 - c1).T)
    margin = config.opening_margin_px * scale
    passes = on_object & (width + margin <= jaw.max_opening_px)
    passes &= inside_fraction(c1, c2, mask) >= config.min_inside_fraction
    passes &= footprints_clear(c1, c2, axis[k], mask, jaw, margin, config)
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
