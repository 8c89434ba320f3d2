"""Layer: analysis. Linear models of the plant and its hydraulic modes.

- :mod:`.linearize`: ``linearize(config, pose)``, finite differences of the plant's own step;
- :mod:`.modes`: the coupled modes along a scenario's trajectory, and their plots.

May import the foundations, physics, controllers (the nominal model), scenarios and sim;
never outputs, studies, envs or command lines.
"""
