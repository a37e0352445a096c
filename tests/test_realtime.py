"""uwteleop.realtime: the site controllers for a user's own loop; the old unchecked controller is gone."""

import math

import pytest

import uwteleop
from uwteleop import realtime
from uwteleop.deploy import MasterController, SlaveController


def test_the_removed_controller_says_what_to_use_instead():
    """The old one-object controller (no input checks, no limits, no fault state) is refused at import
    with a message naming the site controllers, not with a bare AttributeError."""
    with pytest.raises(ImportError, match="MasterController.*SlaveController"):
        from uwteleop.realtime import TeleopController  # noqa: F401
    with pytest.raises(AttributeError, match="no attribute 'Nothing'"):
        realtime.Nothing  # noqa: B018


def test_the_site_controllers_replace_it_where_it_failed():
    """What the removed controller did wrong, done right by the re-exported site controllers: a NaN
    measurement faults (zero command, not a poisoned state) and a forged force of -1e9 N is refused,
    never commanded (the issue's two cases)."""
    cfg = uwteleop.Config()
    m, s = realtime.MasterController(cfg).activate(), realtime.SlaveController(cfg).activate()
    assert realtime.MasterController is MasterController and realtime.SlaveController is SlaveController
    tau, to_m = s.update(0.0, 0.0, 0.0, math.nan)
    assert s.fault is not None and "f_s" in s.fault and math.isfinite(tau) and abs(tau) <= 1000.0
    u, _ = m.update(0.0, 0.0, 0.0, 0.0, None)
    s2 = realtime.SlaveController(cfg).activate()
    s2.update(0.0, 0.0, 0.0, -1e9)
    u2, _ = m.update(1e-3, 0.0, 0.0, 0.0, s2.update(1e-3, 0.0, 0.0, -1e9)[1])
    assert s2.fault is not None and "f_s" in s2.fault
    assert m.fault is not None and math.isfinite(u2) and abs(u2) <= 500.0
