"""The paper's numbers: Tables Ia, Ib, II, IIIa and IIIb of Sec. V, beside which the benchmark
puts its own.

Tables I and III (Figs. 9 and 10, tumble and shelf) map a setting (poses per object-contact
state for Ia/IIIa, surface discretisation for Ib/IIIb) to ``(nodes, nodes in path, time s)``;
Table II maps ``(poses per state, discretisation)`` to the combined and hierarchical figures.
"""

from __future__ import annotations

from typing import Any

PAPER_IA = {5: (60, 14, 109.4), 10: (84, 15, 145.4), 15: (110, 15, 203.3)}
PAPER_IB = {12: (452, 24, 19.7), 20: (1157, 22, 58.5), 40: (4095, 21, 278.5)}
PAPER_IIIA = {3: (7, 3, 0.7), 5: (9, 3, 1.0), 10: (17, 3, 3.7)}
PAPER_IIIB = {12: (86, 7, 1.3), 20: (206, 7, 4.6), 40: (612, 7, 28.9)}
# (poses, discretisation): (combined nodes, combined s, hierarchical nodes, hierarchical s);
# None = "incomplete after 3 hours"
PAPER_II: dict[tuple[int, int], tuple[Any, Any, int, float]] = {
    (5, 12): (1492, 362, 512, 129),
    (5, 20): (3315, 1666, 1216, 168),
    (5, 40): (None, None, 4154, 388),
    (10, 12): (2250, 832, 536, 165),
    (10, 20): (7208, None, 1241, 204),
    (10, 40): (None, None, 4179, 424),
}
