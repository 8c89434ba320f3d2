"""``HydroArmEnv``: the 3-DOF electro-hydraulic arm as a Gymnasium environment.

A plain :class:`gymnasium.Env` holding a :class:`~hydromj.physics.plant.Plant` and a
:class:`~hydromj.scenarios.Scenario` (not ``MujocoEnv``: its action space reads
``ctrlrange`` and its ``do_simulation`` writes ``data.ctrl``, which the hydraulics
callback owns, and ``mj_resetData``/``set_state(qpos, qvel)`` would wipe the
chamber pressures). One ``step`` is one control period: the same order as the
simulator's Python loop (measurements, controller, ``set_valve_commands``,
``plant.step(substeps)``, state check), with the physics stepped by one
``mj_step`` call with the native hydraulics callback, no Python per physics step.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from ..controllers import check_controller, make_controller
from ..measurements import Reference
from ..controllers.nominal import NominalModel
from ..params import PlantConfig, check_payload, plant_config, schedule_value
from ..physics.plant import Plant, load_model
from ..scenarios import Scenario, get_scenario
from ..physics.sensors import Sensors
from ..sim.events import ToolLoads
from ..sim.simulator import check_duration_value, reference_range_problem
from ..sim.state_checks import StateWatch, check_state
from . import randomization

__all__ = ["HydroArmEnv", "OBSERVATION", "OBS_INDEX", "DEFAULT_MAX_VOLTAGE", "BASES"]

logger = logging.getLogger(__name__)

#: Valve voltage of action +-1 when ``valve_limit`` is 0 (unlimited): twice the ~10 V peak that
#: the default scenarios need on joint 1 (BSMC's RMS command there is 7.3 V on ``exp``).
DEFAULT_MAX_VOLTAGE = 20.0
#: Controllers a residual can be added to.
BASES = ("pid", "bsmc", "absmc")
#: Observation layout, (name, size) in order.
OBSERVATION = (("joint_positions", 3), ("joint_velocities", 3), ("head_pressures", 3), ("rod_pressures", 3),
               ("reference_positions", 3), ("reference_velocities", 3))
#: Where each part of :data:`OBSERVATION` lies in the observation vector.
OBS_INDEX = {name: slice(sum(n for _, n in OBSERVATION[:i]), sum(n for _, n in OBSERVATION[:i + 1]))
             for i, (name, _) in enumerate(OBSERVATION)}
#: Scales of ``normalize_observation=True``: angles over pi, velocities over 1 rad/s (pressures: see the class).
ANGLE_SCALE, VELOCITY_SCALE = math.pi, 1.0


class HydroArmEnv(gym.Env, EzPickle):
    r"""Track a scenario's joint trajectory with the three servo-valve voltages of a hydraulic arm.

    The arm of Truong, Ahn et al. (Applied Sciences 2019, 9(6), 1265): two rotary actuators (joints 1
    and 2) and a cylinder driving joint 3 through a linkage, each fed by a servo valve; chamber
    pressures from eqs 5-7 with leakage (eq 48), friction (eq 47), the payload at the tool.

    ## Action Space
    A `Box(-1, 1, (3,), float32)`: valve voltages normalised by the maximum voltage $V_{max}$
    (`max_voltage`; default `hydraulics.valve_limit`, or 20 V when that is 0 = unlimited). Actions outside
    [-1, 1] are clipped. With `base=None` the command is $u = V_{max} a$; with `base="pid"|"bsmc"|"absmc"`
    it is $u = u_{base} + s\,a$, the residual added to that controller's command ($s$ = `residual_scale`,
    default $V_{max}$; the sum is not clipped here, the valve limit acts in the plant when set).

    | Num | Action                      | Min | Max | Name (in XML) | Joint | Type (Unit)     |
    |-----|-----------------------------|-----|-----|---------------|-------|-----------------|
    | 0   | servo-valve 1 command       | -1  | 1   | joint1        | hinge | voltage (V / V_max) |
    | 1   | servo-valve 2 command       | -1  | 1   | joint2        | hinge | voltage (V / V_max) |
    | 2   | servo-valve 3 command       | -1  | 1   | cylinder      | slide | voltage (V / V_max) |

    ## Observation Space
    A `Box(-Inf, Inf, (18,), float64)`: what the controllers see, through the sensor models of
    `config.sensors` when those are on (encoder counts, seeded noise), then the reference. SI units;
    with `normalize_observation=True` angles are divided by pi, velocities by 1 rad/s and pressures
    mapped as $(P - (P_s + P_t)/2) / ((P_s - P_t)/2)$ (tank -1, supply +1).

    | Num | Observation                     | Min  | Max | Name (in XML) | Joint | Type (Unit)              |
    |-----|---------------------------------|------|-----|---------------|-------|--------------------------|
    | 0-2 | joint angles q                  | -Inf | Inf | joint1, joint2, joint3 | hinge | angle (rad)     |
    | 3-5 | joint velocities q_dot          | -Inf | Inf | joint1, joint2, joint3 | hinge | angular velocity (rad/s) |
    | 6-8 | head-chamber pressures P1       | -Inf | Inf | joint1, joint2, cylinder | -   | pressure (Pa, absolute) |
    | 9-11 | rod-chamber pressures P2       | -Inf | Inf | joint1, joint2, cylinder | -   | pressure (Pa, absolute) |
    | 12-14 | reference angles q_d          | -Inf | Inf | joint1, joint2, joint3 | hinge | angle (rad)     |
    | 15-17 | reference velocities q_dot_d  | -Inf | Inf | joint1, joint2, joint3 | hinge | angular velocity (rad/s) |

    ## Rewards
    $r = r_{track} + r_{effort} + r_{rate}$ after each step, with $e = q - q_d$ the true tracking error
    at the new instant, $u$ the valve command of the step and $u^-$ the previous one (0 at the start):

    - $r_{track} = -\sum_j w_{track,j} e_j^2$, `tracking_weight` in 1/rad^2 (default 100: 0.1 rad costs 1);
    - $r_{effort} = -w_{effort} \sum_j u_j^2$, `effort_weight` in 1/V^2 (default 1e-6: 10 V costs 1e-4);
    - $r_{rate} = -w_{rate} \sum_j (u_j - u^-_j)^2$, `rate_weight` in 1/V^2 (default 1e-4): chatter costs,
      a 1 V jump as much as a 1 mrad error.

    A step that ends in divergence adds $-$`termination_penalty` (default 1e5, ten times the return of
    Table 2's PID over a whole 20 s episode on `exp`, about -9e3), so that dying early does not pay.
    `info` holds each term (`reward_tracking`, `reward_effort`, `reward_rate`). Returns of whole `exp`
    episodes with a zero residual: PID `paper` -9285, the tuned PID -1.09, BSMC -0.183, ABSMC -0.178.

    ## Starting State
    At rest at the reference's start $q_d(0)$ plus the drawn `initial_offset` (if randomised), the
    chamber pressures holding the pose against gravity and the payload (`Plant.reset`), valves at 0.
    `reset(seed=...)` seeds `np_random`, from which the domain randomisation (`randomize`) and then the
    sensor noise are drawn; without randomisation the noise is that of `simulate(..., seed=seed)`.

    ## Episode End
    ### Termination
    When the simulator's divergence checks (`hydromj.sim.simulator.check_state`: MuJoCo instability, a
    non-finite state, a chamber pressure above relief, |q_dot| > 20 rad/s, the linkage pin open by more
    than 1 mm) fail after a step, or the base controller's command is not finite. `info["reason"]`
    names the time and the joint; the observation is then the last finite one (never NaN).
    ### Truncation
    At the scenario's duration (`duration`, default the scenario's 20 s: 2000 steps at 10 ms);
    the registered ids also set `max_episode_steps` to 2000 (pass `max_episode_steps=` to `gym.make`
    with a longer `duration` or a shorter `ctrl_dt`).

    ## Arguments
    ```python
    import gymnasium as gym
    import hydromj.envs
    gym.register_envs(hydromj.envs)
    env = gym.make("hydromj/HydroArm-v0", base="bsmc", randomize={"payload": (0.0, 40.0)})
    ```

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `scenario` | **str, path or Scenario** | `"exp"` | reference, payload schedule, tool wrenches (`"sim"`, `"exp"`, a .toml/.csv file) |
    | `config` | **PlantConfig** | Table 1 | plant parameters (sensors, valve limit, mismatch, ...) |
    | `base` | **str or None** | `None` | controller the action is a residual on (`"pid"`, `"bsmc"`, `"absmc"`) |
    | `preset`, `gains` | **str, dict** | `None` | the base controller's preset and gain overrides (need `base`) |
    | `ctrl_dt` | **float** | `config.sim.ctrl_dt` (0.01 s) | control period, a whole multiple of `physics_dt` |
    | `duration` | **float** | scenario's | episode length (s) |
    | `payload` | **float or None** | schedule | constant payload (N) instead of the scenario's schedule |
    | `max_voltage` | **float** | valve limit or 20 V | volts of action 1 |
    | `residual_scale` | **float** | `max_voltage` | volts of residual action 1 (needs `base`) |
    | `normalize_observation` | **bool** | `False` | scale the observation (see above) |
    | `tracking_weight` | **float or 3 floats** | `100` | 1/rad^2 |
    | `effort_weight`, `rate_weight` | **float** | `1e-6`, `1e-4` | 1/V^2 |
    | `termination_penalty` | **float** | `1e5` | subtracted at divergence |
    | `randomize` | **dict** | `None` | (low, high) ranges: `payload` (N), `leakage_scale`, |
    |   |   |   | `bulk_modulus_scale`, `link_mass_scale`, `initial_offset` (rad); see `randomization.py`; |
    |   |   |   | `reference`: a family such as `RandomPointToPoint()`, one reference drawn per episode |
    | `render_mode` | **str** | `None` | `"rgb_array"`: the arm with the reference as a ghost |
    | `width`, `height`, `camera` | **int, int, str** | 640, 480, `"iso"` | rendered frames |
    | `engine` | **str** | `"native"` | the plant's hydraulics callback |

    ## Version History
    * v0: Initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, scenario: str | Scenario = "exp", config: PlantConfig | None = None,
                 base: str | None = None, preset: str | None = None, gains: Mapping[str, Any] | None = None,
                 ctrl_dt: float | None = None, duration: float | None = None, payload: float | None = None,
                 max_voltage: float | None = None, residual_scale: float | None = None,
                 normalize_observation: bool = False, tracking_weight=100.0, effort_weight: float = 1e-6,
                 rate_weight: float = 1e-4, termination_penalty: float = 1e5,
                 randomize: Mapping[str, tuple[float, float]] | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 480, camera: str = "iso", engine: str = "native"):
        EzPickle.__init__(self, scenario=scenario, config=config, base=base, preset=preset, gains=gains,
                          ctrl_dt=ctrl_dt, duration=duration, payload=payload, max_voltage=max_voltage,
                          residual_scale=residual_scale, normalize_observation=normalize_observation,
                          tracking_weight=tracking_weight, effort_weight=effort_weight, rate_weight=rate_weight,
                          termination_penalty=termination_penalty, randomize=randomize, render_mode=render_mode,
                          width=width, height=height, camera=camera, engine=engine)
        self.scenario = get_scenario(scenario)  # a name, a .toml/.csv file or a Scenario
        config = plant_config(config)
        if ctrl_dt is not None:
            config = config.replace(**{"sim.ctrl_dt": float(ctrl_dt)})
        self.config = config
        if base is not None and base not in BASES:
            raise ValueError(f"unknown base '{base}' (choose from: {', '.join(BASES)}, or None)")
        if base is None:  # these shape a base controller's residual; without one they would be ignored
            given = [name for name, v in (("residual_scale", residual_scale), ("preset", preset), ("gains", gains))
                     if v is not None and not (name == "gains" and not v)]  # an empty gains table asks nothing
            if given:
                raise ValueError(f"{', '.join(given)} appl{'ies' if len(given) == 1 else 'y'} to a base controller "
                                 f"and there is none: give base= ({', '.join(BASES)}), or leave "
                                 f"{'it' if len(given) == 1 else 'them'} out (the action is then max_voltage "
                                 "volts per unit)")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if payload is not None:
            payload = check_payload(payload)  # the plant's rule
        self.base, self.preset, self.gains = base, preset, dict(gains or {})
        self.ctrl_dt = config.sim.ctrl_dt
        if base is not None:  # the base controller is built at reset; its preset and gains are checked now
            check_controller(base, NominalModel.from_config(config), self.ctrl_dt, preset=preset, gains=self.gains,
                             where="base: ")
        self.substeps = int(round(self.ctrl_dt / config.sim.physics_dt))  # the frame skip
        self.dt = self.ctrl_dt
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.ctrl_dt)}
        self.duration = self.scenario.duration if duration is None else duration
        check_duration_value(self.duration, self.ctrl_dt)  # simulate()'s rule: finite, at most 3600 s
        self.duration = float(self.duration)
        leaves = reference_range_problem(load_model(), self.scenario.reference, self.duration, self.ctrl_dt)
        if leaves:  # simulate()'s rule: every episode would end in a pressure or tracking failure
            raise ValueError(f"scenario '{self.scenario.name}': {leaves}")
        self.n_instants = int(math.floor(self.duration / self.ctrl_dt + 1e-9)) + 1  # as simulate counts them
        self.schedule = self._payload_schedule(payload)
        limit = config.hydraulics.valve_limit
        self.max_voltage = float(max_voltage if max_voltage is not None else
                                 (limit if limit > 0 else DEFAULT_MAX_VOLTAGE))
        self.residual_scale = float(self.max_voltage if residual_scale is None else residual_scale)
        for name, v in (("max_voltage", self.max_voltage), ("residual_scale", self.residual_scale)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number of volts, got {v}")
        self.normalize_observation = bool(normalize_observation)
        try:
            self.tracking_weight = np.broadcast_to(np.asarray(tracking_weight, dtype=float), (3,)).copy()
        except (ValueError, TypeError):
            raise ValueError(f"tracking_weight must be a number or three numbers, got {tracking_weight!r}") from None
        self._tracking_weights = self.tracking_weight.tolist()
        self.effort_weight, self.rate_weight = float(effort_weight), float(rate_weight)
        self.termination_penalty = float(termination_penalty)
        for name, v in (("tracking_weight", self.tracking_weight), ("effort_weight", self.effort_weight),
                        ("rate_weight", self.rate_weight), ("termination_penalty", self.termination_penalty)):
            if not np.all(np.isfinite(v) & (np.asarray(v) >= 0)):  # a negative weight rewards error; NaN drops it
                raise ValueError(f"{name} must be finite and non-negative, got {v!r}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
                raise ValueError(f"{name} must be a whole number of pixels of at least 2, got {v!r}")
        self.randomize = randomization.check_ranges(randomize)
        randomization.check_configs(self.config, self.randomize)
        self.render_mode, self.width, self.height, self.camera_name = render_mode, int(width), int(height), camera
        self.engine = engine

        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        size = sum(n for _, n in OBSERVATION)
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float64)
        h = config.hydraulics
        mid, half = 0.5 * (h.supply_pressure + h.tank_pressure), 0.5 * (h.supply_pressure - h.tank_pressure)
        normalise = {"joint_positions": (0.0, ANGLE_SCALE), "joint_velocities": (0.0, VELOCITY_SCALE),
                     "head_pressures": (mid, half), "rod_pressures": (mid, half),
                     "reference_positions": (0.0, ANGLE_SCALE), "reference_velocities": (0.0, VELOCITY_SCALE)}
        self._obs_offset, self._obs_scale = np.zeros(size), np.ones(size)
        for name, index in OBS_INDEX.items():
            self._obs_offset[index], self._obs_scale[index] = normalise[name]
        self._reference = self._reference_table()
        self._reference_drawn = False

        self.plant = Plant(config, engine=engine)
        self._plant_config = config
        self.controller = None
        self._controller_config = None
        self._renderer = None
        self._k = self._meas_k = 0
        self._done = True
        self._true_q = self.plant.joint_positions
        self.draw = randomization.EpisodeDraw()

    # ------------------------------------------------------------------ construction

    def _payload_schedule(self, payload):
        """As simulate chooses it: a constant payload, else the config's schedule or newtons, else the scenario's."""
        if payload is not None:
            return ((0.0, float(payload)),)
        p = self.config.payload
        if p.schedule or p.newtons > 0:
            return tuple(tuple(x) for x in (p.schedule or ((0.0, p.newtons),)))
        return tuple(tuple(x) for x in self.scenario.payload_schedule)

    def _reference_table(self, reference=None):
        """q_d, q_dot_d, q_ddot_d at every instant (n, 3), formed as the compiled loop forms them."""
        reference = self.scenario.reference if reference is None else reference
        n = self.n_instants
        t = (np.arange(n, dtype=np.int64) * self.ctrl_dt)[:, None]
        try:
            ref = reference(t)
            table = tuple(np.ascontiguousarray(np.broadcast_to(v, (n, 3)), dtype=np.float64)
                          for v in (ref.position, ref.velocity, ref.acceleration))
        except (ValueError, TypeError):  # a reference that does not broadcast: one instant at a time
            refs = [reference(k * self.ctrl_dt) for k in range(n)]
            table = tuple(np.array([getattr(r, f) for r in refs], dtype=np.float64)
                          for f in ("position", "velocity", "acceleration"))
        return table

    def _ensure_plant(self, cfg: PlantConfig) -> None:
        if cfg != self._plant_config:  # the hydraulics constants live in the callback: a new plant
            self.plant = Plant(cfg, engine=self.engine)
            self._plant_config = cfg

    def _ensure_controller(self, cfg: PlantConfig) -> None:
        if self.base is None:
            return
        if self.controller is None or cfg != self._controller_config:
            self.controller = make_controller(self.base, NominalModel.from_config(cfg), self.ctrl_dt,
                                              preset=self.preset, **self.gains)
            self._controller_config = cfg

    # ------------------------------------------------------------------ gymnasium API

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        d = randomization.draw(self.randomize, rng)
        self.draw = d
        self._ensure_plant(randomization.plant_config(self.config, d))
        self._ensure_controller(randomization.nominal_config(self.config, d))
        if d.reference is not None or self._reference_drawn:  # a reference from the family, or back to the scenario's
            self._reference = self._reference_table(d.reference)
            self._reference_drawn = d.reference is not None
        self._payloads = ([d.payload] * self.n_instants if d.payload is not None else
                          [schedule_value(self.schedule, k * self.ctrl_dt) for k in range(self.n_instants)])
        q0 = self._reference[0][0]
        if d.initial_offset is not None:
            q0 = q0 + np.asarray(d.initial_offset)
        self.plant.reset(q0, payload=self._payloads[0])
        self._loads = ToolLoads(self.plant, getattr(self.scenario, "events", ()))  # the scenario's tool wrenches
        self._loads.apply(0.0)
        if self.controller is not None:
            self.controller.reset()
        # the controller's output hold, as simulate sets it (a step without a controller)
        self.plant.set_command_ramp(np.asarray(getattr(self.controller, "command_ramp", 0.0)) * self.ctrl_dt)
        self._sensors = Sensors(self.config.sensors, rng)
        self._watch = StateWatch(self.plant)
        self._k = 0
        self._done = False
        self._u_prev = np.zeros(3)
        self._measure()
        info = self._info(np.zeros(3), None)
        info["draw"] = self.draw.as_dict()  # what this episode's randomisation drew (empty without one)
        return self._observation(), info

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode has ended: call reset() first")
        plant, k = self.plant, self._k
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,) (one per valve), got shape {a.shape}")
        a = np.clip(a, -1.0, 1.0)
        if self.controller is not None:
            t = k * self.ctrl_dt
            ref = Reference(self._reference[0][k], self._reference[1][k], self._reference[2][k])
            u_base = np.asarray(self.controller.step(t, ref, self._meas), dtype=float)
            u = u_base + self.residual_scale * a
        else:
            u_base = None
            u = self.max_voltage * a
        reason = ""
        if not (math.isfinite(u[0]) and math.isfinite(u[1]) and math.isfinite(u[2])):
            bad = int(np.flatnonzero(~np.isfinite(u))[0])
            reason = f"non-finite valve command at t = {k * self.ctrl_dt:.4f} s (joint {bad + 1})"
        else:
            plant.set_valve_commands(u)
            plant.step(self.substeps)
            k += 1
            self._k = k
            reason = "" if self._watch.ok() else check_state(plant, k * self.ctrl_dt)
        obs = None
        if not reason:
            if self._payloads[k] != plant.payload:
                plant.set_payload(self._payloads[k])
            if self._loads:
                self._loads.apply(k * self.ctrl_dt)
            last = self._meas, self._meas_k, self._true_q, self._true_p1, self._true_p2
            self._measure()  # runs the pending pressure update, which the state check has not seen
            obs = self._observation()
            if not math.isfinite(float(obs.sum())):
                obs = None
                self._meas, self._meas_k, self._true_q, self._true_p1, self._true_p2 = last
                reason = (check_state(plant, k * self.ctrl_dt)
                          or f"state became non-finite at t = {k * self.ctrl_dt:.4f} s")
        if reason:  # the observation stays the last finite one: the state may be non-finite or reset by MuJoCo
            logger.info("episode terminated: %s", reason)
        reward, info = self._get_rew(u)
        self._u_prev = u
        terminated = bool(reason)
        truncated = not terminated and k >= self.n_instants - 1
        self._done = terminated or truncated
        info.update(self._info(u, u_base))
        if terminated:
            reward -= self.termination_penalty
            info["reason"] = reason
        return (self._observation() if obs is None else obs), reward, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from ..outputs import video  # rendering is set up only when a frame is asked for

            replay = video.Replay(self.config)
            vis = replay.model.vis.global_
            vis.offwidth, vis.offheight = max(vis.offwidth, self.width), max(vis.offheight, self.height)
            self._renderer = video.ArmRenderer(replay, self.width, self.height, self.camera_name)
        return self._renderer.render(self._true_q, self._reference[0][self._meas_k])

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ internals

    def _measure(self) -> None:
        """The true state and what the sensors report at the current instant (one sensor read per instant)."""
        true = self.plant.measurements()
        self._meas = self._sensors.read(true)
        self._meas_k = self._k
        self._true_q = true.joint_positions
        self._true_p1, self._true_p2 = true.head_pressures, true.rod_pressures

    def _observation(self) -> np.ndarray:
        m, k = self._meas, self._meas_k
        obs = np.concatenate((m.joint_positions, m.joint_velocities, m.head_pressures, m.rod_pressures,  # OBSERVATION
                              self._reference[0][k], self._reference[1][k]))
        if self.normalize_observation:
            obs = (obs - self._obs_offset) / self._obs_scale
        return obs

    def _get_rew(self, u: np.ndarray) -> tuple[float, dict]:
        """(reward, its terms) at the current instant for command ``u`` (see Rewards)."""
        # plain floats: a dozen numpy calls on 3-vectors would cost more than the rest of the step
        e = [a - b for a, b in zip(self._true_q.tolist(), self._reference[0][self._meas_k].tolist())]
        w = self._tracking_weights
        track = -(w[0] * e[0] * e[0] + w[1] * e[1] * e[1] + w[2] * e[2] * e[2])
        (u0, u1, u2), (v0, v1, v2) = u.tolist(), self._u_prev.tolist()
        effort = -self.effort_weight * (u0 * u0 + u1 * u1 + u2 * u2)
        rate = -self.rate_weight * ((u0 - v0) ** 2 + (u1 - v1) ** 2 + (u2 - v2) ** 2)
        effort, rate = (effort, rate) if math.isfinite(effort + rate) else (0.0, 0.0)  # a non-finite command ends it
        return track + effort + rate, {"reward_tracking": track, "reward_effort": effort, "reward_rate": rate}

    def _info(self, u: np.ndarray, u_base: np.ndarray | None) -> dict:
        k = self._meas_k
        info = {"time": k * self.ctrl_dt, "error": self._true_q - self._reference[0][k],
                "head_pressure": self._true_p1, "rod_pressure": self._true_p2, "command": np.asarray(u, float),
                "payload": self.plant.payload}
        if self.base is not None:
            info["base_command"] = np.zeros(3) if u_base is None else u_base
        return info
