"""The continuous-time mode: the paper's MATLAB simulation (ODE3 at 1e-4 s, the controller as continuous blocks).

In Simulink the paper's controllers are continuous blocks, evaluated at every solver stage; nothing
holds their output over a sampling period. The testbed stands for that by running the controller at
every physics step (``sim.continuous = true``) at a step fine enough that halving it changes the
results by well under 2 % (``CONTINUOUS_DT``; ``docs/paper-notes.md`` "Continuous-time mode" has the
convergence table). ``sim.ctrl_dt`` is then only the logging period (``LOG_DT``, the paper's 1e-4 s):
the controller's integrators and adaptive laws step at ``physics_dt``.
"""

from __future__ import annotations

from ..params import ConfigError, PlantConfig, plant_config

#: Physics and controller step of the continuous mode (s). The stiffest loop is the paper-form ABSMC's
#: position loop on joint 3 (eta1-hat up to 100 N m over psi1 = 0.05 rad/s, through 1/J3 ~ 33 1/m): at
#: 5e-5 s it rings at the step's Nyquist rate, at 2.5e-5 s its RMS errors have converged but its commands
#: still ring on `exp` (12 % sign reversals, 1.9 V increments), at 1.25e-5 s they do not, and halving
#: the step again changes the RMS errors after 1 s by < 0.5 % (docs/paper-notes.md).
CONTINUOUS_DT = 1.25e-5
#: Logging period of the continuous mode (s): the paper's sampling time.
LOG_DT = 1e-4


def continuous_config(config: PlantConfig | None = None, physics_dt: float = CONTINUOUS_DT,
                      log_dt: float = LOG_DT) -> PlantConfig:
    """``config`` in the continuous mode: controller and physics at ``physics_dt``, logged every ``log_dt``."""
    config = plant_config(config)
    try:
        return config.replace(**{"sim.physics_dt": physics_dt, "sim.ctrl_dt": log_dt, "sim.continuous": True})
    except ConfigError as exc:  # said in this function's names (the config's would be sim.physics_dt, sim.ctrl_dt)
        message = str(exc).replace("sim.physics_dt", "physics_dt").replace("sim.ctrl_dt", "log_dt")
        raise ConfigError(message) from None


__all__ = ["CONTINUOUS_DT", "LOG_DT", "continuous_config"]
