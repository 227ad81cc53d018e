"""Objects: specification strings, URDF and mesh loading, materials, convex pieces and primitives."""

from grasprefine.objects.materials import Material, MaterialDefaults, MaterialOverride
from grasprefine.objects.meshfile import DecompositionConfig
from grasprefine.objects.model import ObjectLimits, ObjectModel
from grasprefine.objects.spec import ObjectConfig, dataset_objects, load_object, object_seed, seed_key

__all__ = [
    "DecompositionConfig",
    "Material",
    "MaterialDefaults",
    "MaterialOverride",
    "ObjectConfig",
    "ObjectLimits",
    "ObjectModel",
    "dataset_objects",
    "load_object",
    "object_seed",
    "seed_key",
]
