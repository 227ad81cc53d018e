"""The part of a refiner that its config decides: building it from the config, whether it stops early, and
whether the objective finishes its search."""

from __future__ import annotations

from typing import Any, ClassVar, Generic, Protocol, TypeVar


class StopsEarlyConfig(Protocol):
    """A refiner's frozen config: it says whether the search ends at the first grasp meeting the stop rule."""

    @property
    def early_stop(self) -> bool: ...


ConfigT = TypeVar("ConfigT", bound=StopsEarlyConfig)


class ConfiguredRefiner(Generic[ConfigT]):
    """A :class:`~grasprefine.agents.base.Refiner` built from an instance of its ``config_type`` (None: the
    defaults); a subclass sets ``name`` and ``config_type`` and writes ``search``."""

    name: ClassVar[str]
    config_type: ClassVar[type[Any]]

    def __init__(self, config: ConfigT | None = None) -> None:
        self.config: ConfigT = self.config_type() if config is None else config

    @property
    def stops_early(self) -> bool:
        """Whether the search ends at the first grasp meeting the session's stop rule."""
        return self.config.early_stop

    @property
    def finishes(self) -> bool:
        """Whether the objective's finish (``robust``: the centre phase) follows a search that met the stop rule:
        True unless a refiner says otherwise."""
        return True
