"""Log records beside progress bars (``grasprefine.logs``): above the bars, never through them, and from worker
processes to the process that draws the bars."""

from __future__ import annotations

import io
import logging
import os
import re
import time

import pytest
from tqdm import tqdm

from grasprefine import _mujoco
from grasprefine.logs import LOGGER, above_bars, spawn_pool

CLEARED_THEN_WRITTEN = r"\r +\r{}\n"
"""What ``tqdm.write`` puts on a stream with a bar: the bar's line blanked, the text, then the bar again."""


def _bar(stream) -> tqdm:
    bar = tqdm(total=10, desc="search", file=stream)
    bar.update(3)
    return bar


def test_with_no_handler_configured_warnings_are_written_above_the_bar_and_only_during_it(monkeypatch, capsys):
    monkeypatch.setattr(logging.getLogger(), "handlers", [])  # as in a plain script: Python's last resort
    library = logging.getLogger(LOGGER)
    with _bar(io.StringIO()), above_bars():  # the bar's own stream is another; the records go to stderr
        logging.getLogger("grasprefine.mujoco").warning("MuJoCo: unstable")
        logging.getLogger("grasprefine.mujoco").info("MuJoCo: a detail")  # below the last resort's level
    err = capsys.readouterr().err
    assert err == "MuJoCo: unstable\n"
    assert library.handlers == []
    stream = io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    with _bar(stream), above_bars():
        logging.getLogger("grasprefine.mujoco").warning("MuJoCo: mid-search")
    assert re.search(CLEARED_THEN_WRITTEN.format("MuJoCo: mid-search"), stream.getvalue()), stream.getvalue()


def test_an_applications_console_handler_is_swapped_with_its_level_and_format_and_put_back(monkeypatch):
    stream = io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    console = logging.StreamHandler(stream)
    console.setLevel(logging.ERROR)
    console.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    log_file = logging.StreamHandler(io.StringIO())  # not a console: left as it is
    handlers = [console, log_file]
    root = logging.getLogger()
    monkeypatch.setattr(root, "handlers", handlers)
    with _bar(stream), above_bars():
        assert log_file in root.handlers and console not in root.handlers
        logging.getLogger("grasprefine.mujoco").warning("below the console's level")
        logging.getLogger("grasprefine.mujoco").error("it broke")
    assert root.handlers is handlers
    written = stream.getvalue()
    assert "below the console's level" not in written  # printed once, by no one
    assert re.search(CLEARED_THEN_WRITTEN.format("ERROR grasprefine.mujoco: it broke"), written), written
    assert written.count("it broke") == 1
    assert log_file.stream.getvalue() == "below the console's level\nit broke\n"


def test_a_spawned_workers_warnings_are_logged_in_the_process_that_started_it(caplog):
    instability = f"{_mujoco.mujoco.mju_warningText(_mujoco.mujoco.mjtWarning.mjWARN_BADQACC, 4)} Time = 1.0000."
    with caplog.at_level("WARNING", logger=LOGGER), spawn_pool(1) as pool:
        pool.submit(_mujoco._log_warning, instability).result()
    received = [r for r in caplog.records if r.name == "grasprefine.mujoco"]
    assert len(received) == 1 and received[0].process != os.getpid()
    assert received[0].getMessage().startswith("MuJoCo: Nan, Inf or huge value in QACC at DOF 4.")


def test_a_pool_left_early_cancels_the_jobs_it_has_not_started():
    with pytest.raises(RuntimeError, match="the caller stopped"), spawn_pool(1) as pool:
        futures = [pool.submit(time.sleep, 0.1) for _ in range(8)]
        futures[0].result()
        raise RuntimeError("the caller stopped")  # as a closed generator or a failed store would
    assert futures[0].done() and not futures[0].cancelled()
    assert futures[-1].cancelled()  # never run, where a plain pool's exit would have run them all
