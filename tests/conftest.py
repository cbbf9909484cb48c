"""Hypothesis profiles for the property tests (tests/test_hypothesis.py).

``ci``, the default, derandomises the draw: the test command gives the same
verdict on every machine and every run, so a check fails because the code
changed, not because a new example came up. ``explore`` draws anew each run
and is how new edge cases are looked for (it found the unbalanced
eigenvalues of ``dynamics::stability::balanced``)::

    HYPOTHESIS_PROFILE=explore pytest tests/test_hypothesis.py

An example it finds becomes a deterministic test of its own.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
