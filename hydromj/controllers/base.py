"""The controller interface: a controller sees the nominal model and the measurements, nothing else."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..measurements import Measurements, Reference
from ..nominal import NominalModel


class Controller:
    """Base class for a valve-voltage controller.

    A subclass implements :meth:`step`; :meth:`reset` and :meth:`signals` are
    optional. A minimal controller::

        class MyP(Controller):
            name = "my_p"
            def step(self, t, reference, measurements):
                return 20.0 * (reference.position - measurements.joint_positions)

    Parameters
    ----------
    nominal:
        The nominal model (M0, C0, G0, h, J, F1, F2): all a controller knows of the plant.
    dt:
        The control period in seconds (the command is held between calls).
    gains:
        Keyword overrides of the preset's parameters.
    """

    name = "controller"
    #: Named gain sets; ``default_preset`` picks one per control rate.
    PRESETS: dict[str, dict[str, Any]] = {"default": {}}

    def __init__(self, nominal: NominalModel, dt: float, preset: str | None = None, **gains: Any):
        self.nominal = nominal
        self.dt = float(dt)
        self.preset = preset or self.default_preset(dt)
        if self.preset not in self.PRESETS:
            raise ValueError(f"{self.name}: unknown preset '{self.preset}' (choose from: {', '.join(self.PRESETS)})")
        params = dict(self.PRESETS[self.preset])
        unknown = set(gains) - set(params)
        if unknown and params:
            raise ValueError(f"{self.name}: unknown parameter '{sorted(unknown)[0]}' (known: {', '.join(sorted(params))})")
        params.update(gains)
        self.params = {k: (np.asarray(v, dtype=float) if isinstance(v, (list, tuple)) else v) for k, v in params.items()}
        self.reset()

    @classmethod
    def default_preset(cls, dt: float) -> str:
        """The preset used when none is named, chosen by the control period."""
        return next(iter(cls.PRESETS))

    def reset(self) -> None:
        """Clear internal state (integrators, adaptive parameters) before a run."""

    def step(self, t: float, reference: Reference, measurements: Measurements) -> np.ndarray:
        """Return the three valve voltages for the next control period."""
        raise NotImplementedError

    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals worth logging at this step (e.g. ``torque_desired``); empty by default."""
        return {}
