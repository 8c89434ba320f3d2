"""A controller of your own, run as ``python scripts/run.py --ctrl examples/my_controller.py:MyController``.

A controller sees only the measurements and the nominal model (``self.nominal``); it returns the three
valve voltages for the next control period. Gains live in ``PRESETS`` and can be overridden from a
config file's ``[controller.my_controller]`` table.
"""

import numpy as np

from hydromj.controllers import Controller


class MyController(Controller):
    """Valve command proportional to the joint error, with the reference velocity fed forward."""

    name = "my_controller"
    PRESETS = {"default": {"kp": [20.0, 20.0, 10.0],     # V per rad of error
                           "kv": [30.0, 30.0, 5.0]}}     # V per rad/s of reference velocity

    def step(self, t, reference, measurements):
        error = reference.position - measurements.joint_positions
        return self.params["kp"] * error + self.params["kv"] * reference.velocity
