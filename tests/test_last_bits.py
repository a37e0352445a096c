"""The documents' numbers hold on a machine whose arithmetic differs in the last bit: the tutorial's
channel blocks print, with every time-only signal value moved by -1/0/+1 ulp (``last_bits``), what
the tutorial says -- its exact numbers exactly, its ``A±B`` numbers within B.  The seeds are not the
200 that B was derived from (0-199), so this is a check of the bound on new draws, not a replay."""

from __future__ import annotations

import numpy as np
import pytest

import uwteleop
from last_bits import last_bit_noise, tolerance
from test_tutorial import MAIN, _run
from uwteleop.config.resolve import resolve
from uwteleop.engine import signals as S

CHANNEL_BLOCKS = [b for b in MAIN if "channel.passivity" in b["code"] or "contact-tether" in b["code"]]


def test_the_noise_moves_signal_values_by_one_ulp_at_most():
    cfg = resolve("contact")
    n = 2000
    clean = S.signal_table(cfg, n).copy()
    with last_bit_noise(7):
        moved = S.signal_table(cfg, n).copy()
        again = S.signal_table(cfg, n)
    assert np.all(np.abs(moved - clean) <= np.spacing(np.abs(clean)))
    assert 0.5 < np.mean(moved != clean) < 0.8          # two thirds of the values moved
    assert np.array_equal(moved, again)                 # the same column moves the same way
    assert np.array_equal(S.signal_table(cfg, n), clean)


def test_tolerance_is_the_larger_of_the_spread_and_the_largest_distance_rounded_up():
    assert tolerance(1.0, np.array([1.0, 1.0])) == 0.0
    assert tolerance(1.0, np.array([1.0, 1.3])) == pytest.approx(2.0)     # 4 sqrt 2 s = 1.2
    assert tolerance(5.0, np.array([4.0, 4.0, 4.0])) == pytest.approx(1.0)  # s = 0: the distance


@pytest.mark.parametrize("seed", [1000, 1001, 1002, 1003, 1004, 1005])
def test_the_tutorials_channel_blocks_hold_with_the_last_bits_moved(seed):
    assert len(CHANNEL_BLOCKS) >= 3
    ns = {"__name__": "tutorial", "uwteleop": uwteleop, "np": np}
    with last_bit_noise(seed):
        for block in CHANNEL_BLOCKS:
            _run(block, ns)
