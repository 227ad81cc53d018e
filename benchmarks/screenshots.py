"""Screenshots of a report as a browser shows it, for the docs: headless Chromium at a laptop's window size.

    python benchmarks/screenshots.py runs/demo/report.html docs/figures/report-first-screen.png
    python benchmarks/screenshots.py runs/demo/report.html docs/figures/report-full.png --full-page

Needs Playwright, not one of the package's dependencies (``.venv/bin/pip install playwright``), and a Chromium
it drives: any Chromium or Chrome given with ``--browser`` (a path, or a name on ``PATH`` such as
``chromium``), or Playwright's own, which ``.venv/bin/playwright install chromium`` downloads. The page is read
from disk; any request for something not on disk is refused. The first screen is what a user sees on opening
the report (1280 × 900 CSS pixels by default).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path


def screenshot(page: Path, png: Path, width: int, height: int, full_page: bool, browser: Path | None) -> None:
    """Write ``png``: ``page`` rendered in a ``width`` × ``height`` window (the whole page with ``full_page``).

    Raises:
        SystemExit: Playwright or a browser missing, or the page failed to load.
    """
    try:
        from playwright.sync_api import Error, Route, sync_playwright
    except ImportError:
        sys.exit("error: screenshots need Playwright: .venv/bin/pip install playwright")

    def local_only(route: Route) -> None:
        """Let files through, refuse the network."""
        if route.request.url.startswith("file:"):
            route.continue_()
        else:
            route.abort()

    png.parent.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as playwright:
        try:
            chromium = playwright.chromium.launch(executable_path=browser)
        except Error as error:
            first = str(error).strip().splitlines()[0]
            if browser is None:
                sys.exit(
                    f"error: cannot start Playwright's Chromium ({first}): run `.venv/bin/playwright install "
                    "chromium` or pass --browser"
                )
            sys.exit(f"error: cannot start --browser {browser}: {first}")
        try:
            tab = chromium.new_page(viewport={"width": width, "height": height})
            tab.route("**/*", local_only)
            tab.goto(page.resolve().as_uri(), wait_until="load")
        except Error as error:
            sys.exit(f"error: {page}: {str(error).strip().splitlines()[0]}")
        try:
            tab.screenshot(path=png, full_page=full_page)
        except Error as error:
            sys.exit(f"error: cannot write {png}: {str(error).strip().splitlines()[0]}")
        finally:
            chromium.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("page", type=Path, help="an HTML file (e.g. a run's report.html)")
    parser.add_argument("png", type=Path, help="the screenshot to write")
    parser.add_argument("--width", type=int, default=1280, help="window width, CSS pixels")
    parser.add_argument(
        "--height", type=int, default=900, help="window height, CSS pixels (not the image's with --full-page)"
    )
    parser.add_argument("--full-page", action="store_true", help="the whole page, not only its first screen")
    parser.add_argument("--browser", help="a Chromium or Chrome: a path or a name on PATH (default: Playwright's own)")
    args = parser.parse_args()
    if not args.page.is_file():
        sys.exit(f"error: {args.page}: no such file")
    browser = None
    if args.browser is not None:
        found = shutil.which(args.browser)
        if found is None:
            sys.exit(f"error: --browser {args.browser}: no such executable (a path, or a name on PATH)")
        browser = Path(found)
    screenshot(args.page, args.png, args.width, args.height, args.full_page, browser)
    print(args.png)


if __name__ == "__main__":
    main()
