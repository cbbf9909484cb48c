"""Print the requirements of pidsmc and of its extras, one per line.

    python scripts/requirements.py dev bench docs > requirements.txt

scripts/check.sh installs them while the wheel is still being built (the
wheel itself is then installed with --no-deps, and `pip check` verifies the
result), so the download and unpacking overlap the Rust build instead of
following it. Extras that name pidsmc itself (``dev = ["pidsmc[test]", ...]``)
are expanded here, as pip would.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - the project's own dependency on 3.10
    import tomli as tomllib  # type: ignore[import-not-found,unused-ignore]

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"
SELF = re.compile(r"^pidsmc\[(?P<extras>[^\]]+)\]\s*$")


def requirements(extras: list[str]) -> list[str]:
    """The project's dependencies and those of ``extras``, self-references expanded."""
    project = tomllib.loads(PYPROJECT.read_text())["project"]
    optional: dict[str, list[str]] = project.get("optional-dependencies", {})
    out = list(project.get("dependencies", []))
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        if extra not in optional:
            sys.exit(f"requirements.py: unknown extra {extra!r} (have {sorted(optional)})")
        seen.add(extra)
        for req in optional[extra]:
            m = SELF.match(req)
            if m:
                todo.extend(e.strip() for e in m["extras"].split(","))
            elif req not in out:
                out.append(req)
    return out


if __name__ == "__main__":
    print("\n".join(requirements(sys.argv[1:])))
