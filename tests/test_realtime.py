"""The controller object for a user's own loop reproduces the simulated controller sample by sample."""

import numpy as np

import uwteleop
from uwteleop.realtime import TeleopController


def test_step_replays_the_simulation_exactly():
    """Feed the logged measurements of a run to the controller object: its commands equal the logged
    u_m and tau_s bit for bit (it is the same compiled code with the same state)."""
    traj = uwteleop.simulate("intermittent", **{"sim.t_final": 2.0})
    ctl = TeleopController(traj.config)
    u, tau = [], []
    for k in range(traj.t.size):
        um, ts = ctl.step(*(traj[n][k] for n in ("x_m", "v_m", "a_m", "f_h", "x_s", "v_s", "f_s")))
        u.append(um)
        tau.append(ts)
    np.testing.assert_array_equal(np.array(u), traj["u_m"])
    np.testing.assert_array_equal(np.array(tau), traj["tau_s"])
    assert ctl.estimates["alpha_hat"] != list(traj.config.asmc.alpha_hat0)
    ctl.reset()
    assert ctl.estimates["alpha_hat"] == list(traj.config.asmc.alpha_hat0)
