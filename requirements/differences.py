"""Print the packages whose pinned version differs between two requirement files (a lock and a `pip freeze`).

Usage: python requirements/differences.py requirements-test.txt .venv-latest/versions.txt
"""

import re
import sys
from pathlib import Path

PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")
INSTALLERS = {"pip", "wheel"}
"""Installed in every environment but pinned outside the locks (the Makefile pins pip): not compared."""


def pins(path: Path) -> dict[str, str]:
    """Package name (normalised as PEP 503 does) → pinned version, for every `name==version` line of a file."""
    found = {}
    for line in path.read_text().splitlines():
        match = PIN.match(line.strip())
        if match:
            found[re.sub(r"[-_.]+", "-", match[1]).lower()] = match[2]
    return found


def main(locked: str, installed: str) -> None:
    before, after = pins(Path(locked)), pins(Path(installed))
    names = (before.keys() | after.keys()) - INSTALLERS
    changed = sorted(name for name in names if before.get(name) != after.get(name))
    for name in changed:
        print(f"  {name}: {before.get(name, '-')} -> {after.get(name, '-')}")
    print(f"{len(changed)} of {len(names)} packages differ")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(f"usage: {sys.argv[0]} LOCK_FILE FREEZE_FILE")
    main(sys.argv[1], sys.argv[2])
