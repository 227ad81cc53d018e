"""The one place MuJoCo is imported, after choosing its OpenGL backend, and where its warnings are routed.

MuJoCo reads ``MUJOCO_GL`` when it is first imported: headless EGL by default (Mesa's software renderer works
without a GPU); set ``MUJOCO_GL=osmesa`` before starting Python to use OSMesa instead.

MuJoCo's default warning handler prints to the console and appends to ``MUJOCO_LOG.TXT`` in the current
working directory. :func:`route_warnings` replaces it with Python logging (logger ``grasprefine.mujoco``), so
nothing is written into the user's folder; the simulator calls it before building a scene. The simulation
itself learns of an instability from ``mjData.warning`` (see :data:`INSTABILITY_WARNINGS`), not from the log,
and records it in the trial (``sim_error``); so the log says once per process what an instability means
(and once each other kind of warning) and logs the repeats at DEBUG level, where a run of thousands of trials
would otherwise print hundreds. A warning raised while a thread simulates within :func:`warnings_about` names
what it was simulating (``MuJoCo (object 'urdfs:22'): …``).
"""

import contextlib
import logging
import os
import re
import threading
from collections.abc import Iterator

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
from mujoco import rollout

log = logging.getLogger("grasprefine.mujoco")

INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_INERTIA,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
"""MuJoCo's per-step warnings that make a simulation untrustworthy: a (near) singular inertia matrix, a full
contact or constraint buffer, and NaN, infinite or huge positions, velocities, accelerations or controls
(after the last three MuJoCo resets the state)."""


def _kind(message: str) -> str:
    """A warning's text with its numbers (the DOF, the time, a count) left out: what its repeats share."""
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", message.strip())


_INSTABILITY_KINDS = tuple(_kind(mujoco.mju_warningText(w, 0)) for w in INSTABILITY_WARNINGS)
"""How the texts of :data:`INSTABILITY_WARNINGS` begin, numbers left out (MuJoCo appends the time)."""

_warned: set[str] = set()
"""The kinds of MuJoCo warning this process has logged at WARNING level (see :func:`_log_warning`)."""
_warned_lock = threading.Lock()
_about = threading.local()
"""What the current thread simulates (``name``), for its warnings (:func:`warnings_about`)."""


@contextlib.contextmanager
def warnings_about(name: str) -> Iterator[None]:
    """Name ``name`` (``object 'urdfs:22'``) in the MuJoCo warnings this thread raises within the block; MuJoCo
    calls its warning handler on the thread that steps (a rollout on the calling thread included)."""
    outer = getattr(_about, "name", None)
    _about.name = name
    try:
        yield
    finally:
        _about.name = outer


def _log_warning(message: str) -> None:
    """Log a MuJoCo warning: the first of its kind in this process at WARNING level, its repeats at DEBUG. Every
    instability (:data:`INSTABILITY_WARNINGS`; one often raises several at once) is one kind, said with what it
    means for the trial; another warning's kind is its text without its numbers (:func:`_kind`)."""
    text = message.strip()
    instability = _kind(text).startswith(_INSTABILITY_KINDS)
    kind = "instability" if instability else _kind(text)
    with _warned_lock:
        first = kind not in _warned
        _warned.add(kind)
    about = getattr(_about, "name", None)
    source = "MuJoCo" if about is None else f"MuJoCo ({about})"
    if not first:
        log.debug("%s: %s", source, text)
    elif instability:
        log.warning(
            "%s: %s (the trial fails, and its sim_error names the warning; further instability warnings are "
            "logged at DEBUG level)",
            source,
            text,
        )
    else:
        log.warning("%s: %s (repeats are logged at DEBUG level)", source, text)


def route_warnings() -> None:
    """Send MuJoCo's warnings to Python logging instead of the console and ``MUJOCO_LOG.TXT``.

    A handler installed by the application (``mujoco.set_mju_user_warning``) is left in place.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)


def clear_warnings(data: mujoco.MjData) -> None:
    """Zero the counts of :data:`INSTABILITY_WARNINGS` on ``data``, so that :func:`raised_warnings` tells what
    comes after. (Counts cannot be compared with earlier ones: on a bad position, velocity or acceleration
    MuJoCo resets ``data``, its warning counts with it, and then counts the new warning once.)"""
    for w in INSTABILITY_WARNINGS:
        data.warning[w].number = 0


def raised_warnings(data: mujoco.MjData) -> list[str]:
    """Names of the :data:`INSTABILITY_WARNINGS` raised on ``data`` since :func:`clear_warnings`."""
    return [w.name for w in INSTABILITY_WARNINGS if data.warning[w].number > 0]


__all__ = [
    "INSTABILITY_WARNINGS",
    "clear_warnings",
    "mujoco",
    "raised_warnings",
    "rollout",
    "route_warnings",
    "warnings_about",
]
