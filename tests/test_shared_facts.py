"""Facts two packages state, where the layering keeps one from reading the other's: held equal here."""

from __future__ import annotations

import numpy as np

from mm_control.gains import load_gains
from mm_sim.bridge_config import PARAMETERS as BRIDGE
from mm_sim.rate import K_DR_PAPER


def test_the_bridges_paper_K_dr_is_the_paper_gains_files() -> None:
    """mm_sim's control-rate check defaults to the paper's K_dr (it may not import mm_control, whose gains file
    states it): the two are one value."""
    K_dr = load_gains().arm.K_dr
    np.testing.assert_array_equal(K_dr, np.diag(np.diag(K_dr)))
    assert tuple(float(v) for v in np.diag(K_dr)) == K_DR_PAPER == BRIDGE.default("K_dr")
