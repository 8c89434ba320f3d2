"""The controller interface: a controller sees the nominal model and the measurements, nothing else.

The paper's controllers compute their step in a kernel (:mod:`hydromj._jit`):
``kernel(g, s, w, x, u, sig)`` over flat float64 arrays, ``g`` the gains and
constants, ``s`` the state (integrators, adaptive parameters), ``w`` scratch,
``x`` the inputs (layout ``X_*``: measurements then reference), ``u`` the three
valve voltages and ``sig`` the logged signals (layout ``SIGNALS``). ``step``
calls that kernel, and the simulator's compiled loop calls the same kernel,
so both compute the same numbers bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..measurements import Measurements, Reference
from .nominal import NominalModel
from .observer import filter_for
from ..layout import Layout
from ..params import SensorParams


#: Inputs of a kernel: measurements, then the reference, three entries each.
INPUTS = Layout("Inputs", [("q", 3), ("qd", 3), ("p_head", 3), ("p_rod", 3), ("q_ref", 3), ("qd_ref", 3),
                           ("qdd_ref", 3)])
X = INPUTS.at
#: Below this control period (s) a controller's default preset is its ``tuned-1e-4`` one (one update
#: per physics step, as in the paper's simulation); at or above it, ``tuned-10ms`` (the rig).
FAST_DT = 1e-3


def command_limit(u_max, nominal: NominalModel) -> np.ndarray:
    """The per-joint command limit (V): a controller's ``u_max``, and never more than the rig's valve limit."""
    u_max = np.broadcast_to(np.asarray(u_max, dtype=float), (3,))
    return np.minimum(u_max, nominal.valve_limit) if nominal.valve_limit > 0 else u_max.copy()


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def unbounded_gains(cls) -> set[str]:
    """The gains of ``cls`` that some preset sets to infinity: bounds and gates whose "none" is inf."""
    out = set()
    for preset in getattr(cls, "PRESETS", {}).values():
        for key, value in preset.items():
            try:
                if np.any(np.isinf(np.asarray(value, dtype=float))):
                    out.add(key)
            except (TypeError, ValueError):
                pass
    return out


def check_finite_gains(name: str, gains: dict, unbounded: frozenset[str] | set[str] = frozenset()) -> None:
    """ValueError naming the first gain that is a number (or holds numbers) that is not finite.

    NaN never; +-inf only for the keys in ``unbounded`` (:func:`unbounded_gains`: where the presets themselves
    write "no bound" or "gate off" as inf, a caller may too). Every controller's constructor applies it, so
    the config files, the studies and the API share the rule.
    """
    for key, value in gains.items():
        values = list(np.ravel(value)) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        for v in values:
            if _is_number(v) and not np.isfinite(v):
                if np.isinf(v) and key in unbounded:
                    continue
                hint = " (inf only where a preset uses it: a bound or gate that is off)" if np.isinf(v) else ""
                raise ValueError(f"{name}: gain '{key}' must be finite, got {value!r}{hint}"[:300])


def check_gain(controller: str, key: str, value: Any, default: Any) -> None:
    """TypeError/ValueError naming ``key`` unless ``value`` has the kind of its preset ``default``.

    One rule for every door (config file, study, API): a switch takes true/false only, a gain a number
    or a list of numbers (never true/false, which TOML and Python would take as 1.0), and a command
    limit ``u_max`` is positive.
    """
    if isinstance(default, (bool, np.bool_)):
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{controller}: '{key}' must be true or false, got {value!r}"[:300])
        return
    if default is None or not (_is_number(default) or isinstance(default, (list, tuple, np.ndarray))):
        return  # not a numeric gain (e.g. a name): the controller checks it
    values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if not values or not all(_is_number(v) for v in values):
        raise TypeError(f"{controller}: gain '{key}' must be a number or a list of numbers, got {value!r}"[:300])
    if isinstance(value, (list, tuple, np.ndarray)) and len(values) != 3:
        raise ValueError(f"{controller}: gain '{key}' must be a number or three numbers (one per joint), "
                         f"got {value!r}"[:300])
    if key == "u_max" and not all(v > 0 for v in values):
        raise ValueError(f"{controller}: gain 'u_max' must be positive (a command limit in V), got {value!r}"[:300])


def _same_gain(a, b) -> bool:
    """Whether two gain values are the same numbers (a scalar equals its value repeated per joint)."""
    try:
        return bool(np.all(np.asarray(a, dtype=float) == np.asarray(b, dtype=float)))
    except (TypeError, ValueError):
        return a == b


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

    #: The controller's identifier: its run folder, its ``[controller.<name>]`` gains table, its rows. A subclass
    #: that sets none is named after its class (two unnamed user controllers had both read "controller").
    name = "controller"
    #: The name a reader sees (tables, figures, recordings); ``name`` by default.
    TITLE: str | None = None
    #: Named gain sets; ``default_preset`` picks one per control rate.
    PRESETS: dict[str, dict[str, Any]] = {"default": {}}
    #: What each preset runs, in words a reader understands without the README (the single source of
    #: the form named beside the controller wherever its results appear); a preset not listed has none.
    FORMS: dict[str, str] = {}

    def __init_subclass__(cls, **kwargs: Any):
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__:
            cls.name = cls.__name__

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
        check_finite_gains(self.name, gains, unbounded_gains(type(self)))
        for key, value in gains.items():
            check_gain(self.name, key, value, params.get(key))
        #: The gains given over the preset's that change it (the label names them: what runs is not the preset).
        self.changed_gains = sorted(k for k, v in gains.items() if not _same_gain(v, params.get(k)))
        params.update(gains)
        self.params = {k: (np.asarray(v, dtype=float) if isinstance(v, (list, tuple)) else v) for k, v in params.items()}
        #: The measurement filter between the sensors and the loops (hydromj.controllers.observer), or None.
        self.estimator = filter_for(getattr(nominal, "sensors", SensorParams()), self.dt, self.params)
        #: The output hold per valve: 0 a step each period (zero-order hold), r > 0 a linear ramp to each new
        #: command over r control periods (the preset's ``command_ramp``; the simulator sets the plant's valve input so).
        self.command_ramp = np.broadcast_to(np.asarray(self.params.get("command_ramp", 0.0), dtype=float), (3,)).copy()
        self.reset()

    @classmethod
    def default_preset(cls, dt: float) -> str:
        """The preset used when none is named, chosen by the control period."""
        return next(iter(cls.PRESETS))

    def form(self, continuous: bool = False) -> str:
        """The form that runs: the preset's words (:attr:`FORMS`) and the rate, e.g. "paper form, continuous"."""
        words = self.FORMS.get(self.preset, "")
        changed = getattr(self, "changed_gains", ())
        if changed:
            words = f"{words}, gains changed: {', '.join(changed)}" if words else f"gains changed: {', '.join(changed)}"
        rate = "continuous" if continuous else f"every {self.dt * 1e3:g} ms"
        return f"{words}, {rate}" if words else rate

    def label(self, continuous: bool = False) -> str:
        """The controller's name with its form, e.g. "BSMC (sampled-data: force loop open, every 10 ms)"."""
        return f"{self.TITLE or self.name} ({self.form(continuous)})"

    def reset(self) -> None:
        """Clear internal state (integrators, adaptive parameters) before a run."""

    def step(self, t: float, reference: Reference, measurements: Measurements) -> np.ndarray:
        """Return the three valve voltages for the next control period."""
        raise NotImplementedError

    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals worth logging at this step (e.g. ``torque_desired``); empty by default."""
        return {}

    #: Each signal's SI unit: one string for every component, or one per joint (joint 3's actuator is a
    #: cylinder: its force is in N where the rotary actuators' is in N m). A signal left out has none.
    SIGNAL_UNITS: dict[str, str | tuple[str, str, str]] = {}

    def signal_units(self) -> dict[str, str | tuple[str, str, str]]:
        """:attr:`SIGNAL_UNITS`, or what this controller's form makes them (the recording labels its signals so)."""
        return dict(self.SIGNAL_UNITS)


class FunctionController(Controller):
    """A controller made from a plain function ``command(t, reference, measurements) -> 3 volts``.

    For open-loop tests and quick experiments::

        ctrl = FunctionController(nominal, dt, command=lambda t, ref, meas: np.array([1.0, 0.0, 0.0]))
    """

    name = "function"

    def __init__(self, nominal: NominalModel, dt: float, command=None, name: str | None = None,
                 preset: str | None = None, **gains: Any):
        if preset is not None or gains:
            raise ValueError(f"FunctionController takes no preset or gains, got {sorted(gains) or [preset]}")
        if not callable(command):
            raise ValueError("FunctionController needs command=callable(t, reference, measurements)")
        self._command = command
        if name:
            self.name = name
        super().__init__(nominal, dt)

    def step(self, t, reference, measurements):
        return np.asarray(self._command(t, reference, measurements))  # the simulator checks and converts it


class KernelController(Controller):
    """A controller whose step is a kernel (see the module docstring).

    A subclass sets ``KERNEL_ID`` (which kernel the simulator's compiled loop
    calls), ``KERNEL`` (the same kernel, called by :meth:`step`) and ``SIGNALS``
    (name, size) pairs laid out in ``sig``, and builds ``self._g`` (gains),
    ``self._s`` (state) and ``self._w`` (scratch) in :meth:`reset`, calling
    :meth:`_init_buffers` first.
    """

    KERNEL_ID: int | None = None
    KERNEL = None
    SIGNALS: tuple[tuple[str, int], ...] = ()

    def _init_buffers(self) -> None:
        self._x = np.zeros(INPUTS.size)
        self._u = np.zeros(3)
        self._sig = np.zeros(sum(n for _, n in self.SIGNALS))
        self._stepped = False
        if getattr(self, "estimator", None) is not None:
            self.estimator.reset()

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(g, s, w, x, u, sig): the arrays the kernel reads and writes, live (not copies)."""
        return self._g, self._s, self._w, self._x, self._u, self._sig

    def step(self, t, reference, measurements):
        if self.estimator is not None:
            measurements = self.estimator.update(measurements)
        x = self._x
        for name, value in (("q", measurements.joint_positions), ("qd", measurements.joint_velocities),
                            ("p_head", measurements.head_pressures), ("p_rod", measurements.rod_pressures),
                            ("q_ref", reference.position), ("qd_ref", reference.velocity),
                            ("qdd_ref", reference.acceleration)):
            INPUTS.view(x, name)[:] = value
        type(self).KERNEL(self._g, self._s, self._w, x, self._u, self._sig)
        self._stepped = True
        return self._u.copy()

    def signals(self):
        out, i = {}, 0
        for name, n in self.SIGNALS:
            out[name] = self._sig[i:i + n].copy()
            i += n
        return out


def compiled_kernel(controller: Controller) -> int | None:
    """The ``KERNEL_ID`` the compiled loop may run for ``controller``, or None.

    None unless the class that declares the kernel also defines the behaviour
    the controller has: a subclass that overrides ``step``, ``reset`` or
    ``signals`` (or that declares no kernel) runs in the Python loop.
    """
    cls = type(controller)
    owner = next((c for c in cls.__mro__ if "KERNEL_ID" in c.__dict__), None)
    if owner is None or owner.__dict__["KERNEL_ID"] is None or not issubclass(owner, KernelController):
        return None
    if getattr(controller, "estimator", None) is not None:  # the measurement filter runs in Python
        return None
    for name in ("step", "reset", "signals", "kernel_arrays"):
        if getattr(cls, name) is not getattr(owner, name):
            return None
    if getattr(cls, "KERNEL") is not getattr(owner, "KERNEL"):
        return None
    return int(owner.KERNEL_ID)
