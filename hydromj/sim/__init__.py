"""Layer: simulation. Wires a controller to the plant at its control period and keeps what the run logged.

- :mod:`.simulator`: ``simulate`` (the Python loop) and its inputs' checks;
- :mod:`.compiled_loop`: the same loop compiled for the built-in controllers;
- :mod:`.state_checks`: divergence and MuJoCo warnings, naming the time and the joint;
- :mod:`.result`, :mod:`.frames`: :class:`~.result.RunResult`, saved and loaded, and as data frames;
- :mod:`.metrics`: RMS after the transient, chatter and command measures;
- :mod:`.run_folder`: staging a run folder and moving it into place;
- :mod:`.continuous`: the continuous-time mode (the paper's simulation: controller at every physics step).

May import the foundations, :mod:`hydromj.physics`, :mod:`hydromj.controllers` and
:mod:`hydromj.scenarios`; never analysis, outputs, studies, envs or command lines.
"""
