"""Statistics over seeds: the 95% Student-t interval and the rule that calls one method ahead."""

from __future__ import annotations

_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


def t_quantile(df: int) -> float:
    """0.975 quantile of Student's t with `df` degrees of freedom (1.96 beyond the table)."""
    return _T975.get(df, 1.96)
