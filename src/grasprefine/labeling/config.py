"""Settings of the geometric 2D-keypoint labeller, in pixels or degrees as the method states them.

Pixel settings are given for an image ``reference_width`` pixels wide and scale linearly with the width of
the image being labelled (areas with its square), so the same settings work at any resolution.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LabelerConfig:
    """Every threshold of the labeller.

    Attributes:
        fallback: when the published checks give no candidate, propose best-effort ``fallback`` candidates
            (:mod:`grasprefine.labeling.fallback`). Off by default: the method as published.
        fallback_antipodal_tolerance_deg: fallback: relaxed antipodal tolerance at both contacts, degrees.
        fallback_direction_step_deg: fallback: grasp directions tried through each keypoint, degrees apart.
        fallback_clearance_px: fallback: at the widest opening, each jaw starts at least this far from its
            contact, pixels.
        fallback_min_inside_fraction: fallback: at least this fraction of the grasp line lies on the object.
        fallback_max_candidates: fallback: at most this many candidates (the cheapest after de-duplication).
        reference_width: image width, pixels, for which the pixel settings are stated (the fallback's too).
        min_object_height_m: segmentation: a pixel is object if it stands this far above the table plane, metres.
        plane_inlier_m: segmentation: RANSAC inlier distance for the table plane, metres.
        plane_iterations: segmentation: RANSAC iterations (seeded, deterministic).
        noise_floor_m: segmentation: depth with less per-pixel noise than this is exact (a renderer's) and used
            as it is; noisier depth is repaired first (see :mod:`grasprefine.labeling.segment`), metres.
        denoise_kernel_px: segmentation: median filter size for noisy depth, pixels (3 or 5).
        noise_inlier_factor: segmentation: for noisy depth, the plane inlier distance is at least this times
            the measured noise.
        noise_height_factor: segmentation: for noisy depth, the object's height threshold is at least this
            times the measured noise (the median filter leaves ≈ 0.3 of the noise on flat surfaces).
        min_object_area_px: segmentation: smaller connected regions are noise, pixels².
        min_hole_area_px: contours: smaller holes are noise and are filled, pixels².
        simplify_fraction: contours: ``approxPolyDP`` tolerance as a fraction of the contour's perimeter.
        keypoint_spacing_px: skeleton: keypoints are sampled about this far apart along branches, pixels.
        min_keypoint_radius_px: skeleton: points with a smaller inscribed radius are spurs, pixels.
        circle_tolerance_px: contacts: a contour point is near a keypoint circle of radius r if its distance
            from the centre is within [r - tolerance, r * (1 + circle_band) + tolerance], pixels.
        circle_band: contacts: relative outer band of the circle (see ``circle_tolerance_px``).
        opposite_tolerance_deg: contacts: seen from the circle's centre, the two contacts are 180° ± this apart.
        antipodal_tolerance_deg: contacts: the grasp line is within this of the contour normal at both contacts.
        min_straight_edge_px: contacts: a contact must lie on a simplified-contour edge at least this long, pixels.
        contact_step_px: contacts: spacing of the contour samples that are tried as contacts, pixels.
        opening_margin_px: the opening is the contact distance plus this margin (half on each side), pixels.
        max_footprint_overlap: a finger footprint at its open position may overlap the object by this fraction.
        min_inside_fraction: at least this fraction of the grasp line between the contacts lies on the object.
        direction_bin_deg: per keypoint, only the most antipodal pair in each grasp-direction bin is kept, degrees.
        dedup_iou: a candidate whose rectangle overlaps a better one by more than this IoU is a duplicate.
    """

    fallback: bool = False
    fallback_antipodal_tolerance_deg: float = 30.0
    fallback_direction_step_deg: float = 5.0
    fallback_clearance_px: float = 2.0
    fallback_min_inside_fraction: float = 0.75
    fallback_max_candidates: int = 10
    reference_width: int = 640
    min_object_height_m: float = 0.003
    plane_inlier_m: float = 0.001
    plane_iterations: int = 64
    noise_floor_m: float = 0.0003
    denoise_kernel_px: int = 5
    noise_inlier_factor: float = 1.5
    noise_height_factor: float = 2.0
    min_object_area_px: float = 60.0
    min_hole_area_px: float = 30.0
    simplify_fraction: float = 0.008
    keypoint_spacing_px: float = 15.0
    min_keypoint_radius_px: float = 2.0
    circle_tolerance_px: float = 2.0
    circle_band: float = 0.35
    opposite_tolerance_deg: float = 75.0
    antipodal_tolerance_deg: float = 15.0
    min_straight_edge_px: float = 5.0
    contact_step_px: float = 1.0
    opening_margin_px: float = 12.0
    max_footprint_overlap: float = 0.1
    min_inside_fraction: float = 0.9
    direction_bin_deg: float = 10.0
    dedup_iou: float = 0.5

    def scale(self, image_width: int) -> float:
        """Factor applied to pixel settings for an image ``image_width`` pixels wide."""
        return image_width / self.reference_width
