"""The experiment pipeline: configuration, per-object tasks, executors, and the resumable run."""

from grasprefine.pipeline.config import RunConfig, config_from_dict, load_config
from grasprefine.pipeline.run import dataset_objects, run_experiment

__all__ = ["RunConfig", "config_from_dict", "dataset_objects", "load_config", "run_experiment"]
