"""The experiment pipeline: configuration, per-object tasks, executors, the resumable run, and the run folder."""

from grasprefine.pipeline.config import RefineMode, RunConfig, command_config, config_from_dict, load_config
from grasprefine.pipeline.folder import Run, RunErrors, RunFolderError, open_run
from grasprefine.pipeline.run import dataset_objects, run_experiment

__all__ = [
    "RefineMode",
    "Run",
    "RunConfig",
    "RunErrors",
    "RunFolderError",
    "command_config",
    "config_from_dict",
    "dataset_objects",
    "load_config",
    "open_run",
    "run_experiment",
]
