"""Layer: physics. The rig as a MuJoCo plant: arm mechanics in MJCF plus the hydraulics that drive it.

- :mod:`.hydraulics`: the chamber-pressure equations (eqs 5-7, leakage 48), pure floats, no MuJoCo;
- :mod:`.linkage`: joint 3's cylinder geometry (eqs A3-A6), shared with the nominal model;
- :mod:`.callback`: the userdata layout and the readable Python ``mjcb_control``;
- :mod:`.native`: the same callback compiled (numba), checked against the Python one;
- :mod:`.model_params`: the config written into the compiled MJCF (geometry, masses, friction);
- :mod:`.plant`: :class:`~.plant.Plant`, one MjModel/MjData with its callback and named accessors;
- :mod:`.sensors`: encoder and pressure-transducer models between plant and controller.

May import the foundations (``params``, ``measurements``, ``layout``, ``_jit``) only:
never the controllers, the simulator, outputs, studies or command lines.
"""
