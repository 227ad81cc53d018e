"""The geometric 2D-keypoint grasp labeller: candidates (x, y, θ, w) from the overhead image alone."""

from grasprefine.labeling.config import LabelerConfig
from grasprefine.labeling.labeler import Candidate, JawGeometry, LabelResult, label_image, label_mask

__all__ = ["Candidate", "JawGeometry", "LabelResult", "LabelerConfig", "label_image", "label_mask"]
