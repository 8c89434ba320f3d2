"""Layer: analysis. Linear models of the plant, its hydraulic modes, and parameters identified from logged data.

- :mod:`.linearize`: ``linearize(config, pose)``, finite differences of the plant's own step;
- :mod:`.modes`: the coupled modes along a scenario's trajectory, and their plots;
- :mod:`.identify`: plant parameters estimated from a log by an output-error fit through the plant.

May import the foundations, physics, controllers (the nominal model), scenarios and sim;
never outputs, studies, envs or command lines.
"""
