"""Screenshots of a report as a browser shows it, for the docs: headless Chromium at a laptop's window size.

    python benchmarks/screenshots.py runs/demo/report.html docs/figures/report-first-screen.png
    python benchmarks/screenshots.py runs/demo/report.html docs/figures/report-full.png --height 4200

Needs a Chromium (Debian: ``apt-get install chromium``); nothing is downloaded. The first screen is what a
user sees on opening the report (1280 × 900 CSS pixels by default).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
"""Executables tried, in order."""
QUIET = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)
"""Flags for a headless browser that contacts nothing."""


def screenshot(page: Path, png: Path, width: int, height: int) -> None:
    """Write ``png``: ``page`` rendered in a ``width`` × ``height`` window.

    Raises:
        SystemExit: no browser found, or it failed.
    """
    browser = next((found for name in BROWSERS if (found := shutil.which(name))), None)
    if browser is None:
        sys.exit(f"error: no browser found ({', '.join(BROWSERS)}); install Chromium")
    png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as profile:
        command = [browser, *QUIET, f"--user-data-dir={profile}", f"--window-size={width},{height}"]
        command += [f"--screenshot={png.resolve()}", page.resolve().as_uri()]
        done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    if done.returncode != 0 or not png.is_file():
        sys.exit(f"error: {browser} failed: {done.stderr.strip().splitlines()[-1:]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("page", type=Path, help="an HTML file (e.g. a run's report.html)")
    parser.add_argument("png", type=Path, help="the screenshot to write")
    parser.add_argument("--width", type=int, default=1280, help="window width, CSS pixels")
    parser.add_argument("--height", type=int, default=900, help="window height, CSS pixels")
    args = parser.parse_args()
    if not args.page.is_file():
        sys.exit(f"error: {args.page}: no such file")
    screenshot(args.page, args.png, args.width, args.height)
    print(args.png)


if __name__ == "__main__":
    main()
