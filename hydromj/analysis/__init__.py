"""Layer: analysis. Linear models of the plant, its hydraulic modes, and parameters identified from logged data.

- :mod:`.linearize`: ``linearize(config, pose)``, finite differences of the plant's own step;
- :mod:`.modes`: the coupled modes along a scenario's trajectory, and their plots;
- :mod:`.force_loop`: the paper's torque loop sampled with a zero-order hold (1 - K2 Ts, and on the linearisation).
- :mod:`.identify`: plant parameters estimated from a log by an output-error fit through the plant.

May import the foundations, physics, controllers (the nominal model), scenarios and sim;
never outputs, studies, envs or command lines.
"""
