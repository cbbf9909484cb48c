"""``python -m pidsmc``: the same as the ``pidsmc`` console script."""

from pidsmc.cli import main

raise SystemExit(main())
