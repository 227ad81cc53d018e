"""The versions of grasprefine and of the libraries whose releases move its numbers (physics, learning, arrays).

A run records them when it starts (``meta.versions`` of its results database) and its report names them;
``docs/benchmarks.md`` names them beside every machine line; ``requirements-test.txt`` pins them all.
"""

from __future__ import annotations

from importlib import metadata

RESULT_PACKAGES = ("mujoco", "torch", "numpy", "pybullet")
"""The libraries whose versions a result depends on most: a new release of any can move simulated numbers."""


def versions() -> dict[str, str]:
    """``grasprefine`` and each of :data:`RESULT_PACKAGES` → its installed version (``"not installed"`` if
    absent), read from package metadata without importing the libraries."""
    found = {}
    for name in ("grasprefine", *RESULT_PACKAGES):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def versions_text(recorded: dict[str, str] | None = None) -> str:
    """The versions as one line, ``grasprefine 0.1.0, mujoco 4.0.1, …`` (the installed ones by default)."""
    shown = versions() if recorded is None else recorded
    return ", ".join(f"{name} {version}" for name, version in shown.items())


def changed(recorded: dict[str, str]) -> dict[str, tuple[str, str]]:
    """The packages whose installed version differs from ``recorded``: name → (recorded, installed)."""
    now = versions()
    return {name: (was, now.get(name, "not installed")) for name, was in recorded.items() if now.get(name) != was}
