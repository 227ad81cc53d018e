"""Objects: specification strings, mesh loading, convex pieces and primitives."""

from grasprefine.objects.meshfile import DecompositionConfig
from grasprefine.objects.model import ObjectLimits, ObjectModel
from grasprefine.objects.spec import ObjectConfig, load_object

__all__ = ["DecompositionConfig", "ObjectConfig", "ObjectLimits", "ObjectModel", "load_object"]
