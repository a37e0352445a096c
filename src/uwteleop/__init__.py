"""uwteleop: force-reflecting teleoperation of underwater manipulators.

Implements Kwon, Ryu, Lee, Hong, "Design of a Teleoperation Controller for an Underwater Manipulator":
an adaptive sliding mode controller on the slave (eqs. 16-25), a disturbance observer on the master
(eqs. 28-33) and force reflection (eq. 34), simulated as a sampled-data loop (Sec. 6).

    >>> import uwteleop
    >>> traj = uwteleop.simulate("contact", **{"asmc.K_d": 80.0})
    >>> traj.metrics["rms_pos_error"]
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import ConfigError, SimulationDiverged, UwteleopError
from .params import Config
from .scenarios import SCENARIOS, Scenario, get_scenario
from .trajectory import Trajectory

__all__ = ["simulate", "Config", "Scenario", "SCENARIOS", "Trajectory", "ConfigError",
           "SimulationDiverged", "UwteleopError", "get_scenario", "__version__"]


def simulate(scenario="free", config: Config | None = None, **overrides) -> Trajectory:
    """Simulate a scenario and return its :class:`Trajectory`.

    Parameters
    ----------
    scenario : str or Scenario or Config
        ``"free"``, ``"contact"``, ``"intermittent"`` (Figs. 4-6), another name of
        ``uwteleop.SCENARIOS``, a Scenario object, or a full Config.
    config : Config, optional
        Base configuration the scenario's overrides apply to (default: the paper's values).
    **overrides
        Config keys, dotted (``**{"asmc.K_d": 80}``) or with a double underscore (``asmc__K_d=80``).

    Raises
    ------
    ConfigError
        On an unknown key, a wrong type or a value out of range.
    SimulationDiverged
        If the loop diverges; ``err.trajectory`` holds the samples computed before.
    """
    from .sim import simulate_config

    if isinstance(scenario, Config):
        cfg, name = scenario, "custom"
    else:
        sc = get_scenario(scenario)
        cfg, name = sc.config(config), sc.name
    if overrides:
        cfg = cfg.with_overrides(overrides)
    return simulate_config(cfg, name=name)
