"""Values printed in the paper, for side-by-side comparison.

Tables 2 and 3 of the PID-SMC paper ("standard simulation"), per link.
NOTES section 8 explains why they cannot be matched numerically.
"""

from __future__ import annotations

#: Table 2: IAE per link (links 1, 2, 3) for each method.
TABLE2_IAE: dict[str, tuple[float, float, float]] = {
    "pid_smc": (0.0030, 0.0023, 0.0040),
    "iosmc": (0.0032, 0.0059, 0.0041),
    "smc": (0.0037, 0.0068, 0.0052),
    "ctc": (0.0060, 0.0077, 0.0058),
}

#: Table 3: ISV per link for each method.
TABLE3_ISV: dict[str, tuple[float, float, float]] = {
    "pid_smc": (2.7351, 2.2880, 12.133),
    "iosmc": (2.7230, 2.2900, 11.866),
    "smc": (2.7170, 2.2870, 11.878),
    "ctc": (2.7120, 2.2530, 11.810),
}

#: Display names used in the paper's tables.
LABELS: dict[str, str] = {
    "pid_smc": "Proposed",
    "iosmc": "IOSMC",
    "smc": "SMC",
    "ctc": "CTC",
}


def ranking(values: dict[str, tuple[float, float, float]], link: int) -> list[str]:
    """Controllers ordered best (smallest) first on one link (0-based)."""
    return sorted(values, key=lambda name: values[name][link])
