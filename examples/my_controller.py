"""A controller of your own, run as ``python scripts/run.py --ctrl examples/my_controller.py:MyController``.

A controller sees only the measurements and the nominal model (``self.nominal``); it returns the three
valve voltages for the next control period. Gains live in ``PRESETS`` and can be overridden from a
config file's ``[controller.my_controller]`` table.
"""

from hydromj.controllers import Controller


class MyController(Controller):
    """Valve command proportional to the joint error, with the reference velocity fed forward."""

    name = "my_controller"
    # joint 3's cylinder acts through the linkage, so no one constant maps its reference velocity to a
    # valve voltage (5 V s/rad left 11 deg of error): its proportional term does the work instead
    PRESETS = {"default": {"kp": [20.0, 20.0, 100.0],    # V per rad of error
                           "kv": [30.0, 30.0, 0.0]}}     # V per rad/s of reference velocity

    def step(self, t, reference, measurements):
        error = reference.position - measurements.joint_positions
        return self.params["kp"] * error + self.params["kv"] * reference.velocity
