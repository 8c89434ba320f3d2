"""Kernels: the compiled and the plain-Python forms agree; which controllers the compiled loop runs."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj import _jit
from hydromj.controllers import PID, make_controller
from hydromj.controllers.base import compiled_kernel
from hydromj.measurements import Measurements, Reference
from hydromj.controllers.nominal import NominalModel
from hydromj.params import PlantConfig
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate

ROOT = Path(__file__).resolve().parent.parent

#: Twenty steps of each paper controller on varying inputs; prints the commands and signals as JSON.
SCRIPT = r"""
import json, sys
import numpy as np
from hydromj import _jit
from hydromj.controllers import make_controller
from hydromj.measurements import Measurements, Reference
from hydromj.params import PlantConfig
from hydromj.controllers.nominal import NominalModel

out = {"jit": _jit.ENABLED}
nom = NominalModel.from_config(PlantConfig())
for name in ("pid", "bsmc", "absmc"):
    c = make_controller(name, nom, 1e-3, preset="paper")
    rows = []
    for k in range(20):
        m = Measurements(0.0, np.array([0.1, 0.5, 0.9]) + 0.01 * k, np.array([0.2, -0.1, 0.3]) - 0.02 * k,
                         np.array([40e5, 45e5, 55e5]) + 1e4 * k, np.array([35e5, 40e5, 30e5]) - 1e4 * k)
        r = Reference(np.array([0.12, 0.48, 0.95]), np.array([0.25, -0.05, 0.2]), np.array([0.5, -0.3, 0.1]))
        u = c.step(k * 1e-3, r, m)
        rows.append(list(u) + [float(v) for s in c.signals().values() for v in s])
    out[name] = rows
print(json.dumps(out))
"""


def run_script(jit: bool) -> dict:
    env = dict(os.environ, HYDROMJ_JIT="1" if jit else "0", PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=120,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_plain_python_fallback_computes_the_same_steps():
    """Without numba the kernels run as plain Python; same float operations, same libm."""
    compiled, plain = run_script(True), run_script(False)
    assert compiled["jit"] is True and plain["jit"] is False
    for name in ("pid", "bsmc", "absmc"):
        np.testing.assert_allclose(np.array(plain[name]), np.array(compiled[name]), rtol=1e-12, atol=1e-300)


def test_step_is_the_kernel_bit_for_bit():
    """Controller.step and a direct kernel call on the same arrays give the same numbers."""
    nom = NominalModel.from_config(PlantConfig())
    m = Measurements(0.0, np.array([0.1, 0.5, 0.9]), np.array([0.2, -0.1, 0.3]),
                     np.array([40e5, 45e5, 55e5]), np.array([35e5, 40e5, 30e5]))
    r = Reference(np.array([0.12, 0.48, 0.95]), np.array([0.25, -0.05, 0.2]), np.array([0.5, -0.3, 0.1]))
    for name in ("pid", "bsmc", "absmc"):
        a, b = make_controller(name, nom, 1e-4), make_controller(name, nom, 1e-4)
        for _ in range(5):
            ua = a.step(0.0, r, m)
            g, s, w, x, u, sig = b.kernel_arrays()
            x[:] = np.concatenate([m.joint_positions, m.joint_velocities, m.head_pressures, m.rod_pressures,
                                   r.position, r.velocity, r.acceleration])
            type(b).KERNEL(g, s, w, x, u, sig)
            assert np.array_equal(ua, u)
            assert np.array_equal(a.kernel_arrays()[1], s)


class ScaledPID(PID):
    name = "scaled_pid"

    def step(self, t, reference, measurements):
        return 0.5 * super().step(t, reference, measurements)


class RenamedPID(PID):
    name = "renamed_pid"


def test_only_unchanged_kernel_controllers_run_compiled():
    nom, dt = NominalModel.from_config(PlantConfig()), 1e-2
    assert compiled_kernel(make_controller("absmc", nom, dt)) is not None
    assert compiled_kernel(RenamedPID(nom, dt)) == compiled_kernel(PID(nom, dt))
    assert compiled_kernel(ScaledPID(nom, dt)) is None
    cfg = PlantConfig()
    r = simulate(ScaledPID(nom, dt), get_scenario("sim"), cfg, duration=0.05)
    assert r.meta["loop"] == "python" and r.status == "ok"


def test_kernel_cache_stamp_covers_every_kernel_file():
    package = Path(_jit.__file__).parent
    for name in _jit.KERNEL_SOURCES:
        assert (package / name).is_file(), name
    assert len(_jit.sources_stamp()) == 40
    # every file that compiles a kernel is stamped: numba's cache sees only a kernel's own file, so a
    # kernel compiled into another (the loop into which the controllers' kernels are compiled) must be
    defining = {p.relative_to(package).as_posix() for p in package.rglob("*.py")
                if "@kernel" in p.read_text() or "@_jit.kernel" in p.read_text()}
    # and every module a kernel is made of by a call (``_jit.kernel(module.function)``)
    for p in package.rglob("*.py"):
        for module in __import__("re").findall(r"_jit\.kernel\((\w+)\.", p.read_text()):
            defining |= {f.relative_to(package).as_posix() for f in package.rglob(f"{module}.py")}
    assert defining <= set(_jit.KERNEL_SOURCES), sorted(defining - set(_jit.KERNEL_SOURCES))


@pytest.mark.skipif(not _jit.ENABLED, reason="needs numba")
def test_a_fresh_process_runs_the_compiled_loop_from_the_cache():
    """Imports, plant, cached kernels and a short paper-rate ABSMC run in a new process (cache warm): the loop
    is the compiled one, loaded from numba's cache with no compilation. What it costs in seconds is measured
    by ``hydromj/cli/bench.py``, never asserted here (issue 20 item 11: 7.7 s against 3 s on a loaded machine)."""
    script = ("from hydromj.controllers import make_controller\n"
              "from hydromj.params import PlantConfig\n"
              "from hydromj.scenarios import get_scenario\n"
              "from hydromj.controllers.nominal import NominalModel\n"
              "from hydromj.sim import compiled_loop\n"
              "from hydromj.sim.simulator import simulate\n"
              "cfg = PlantConfig().replace(**{'sim.ctrl_dt': 1e-4})\n"
              "r = simulate(make_controller('absmc', NominalModel.from_config(cfg), 1e-4), get_scenario('sim'), cfg, duration=0.01)\n"
              "stats = compiled_loop._run_instants.stats\n"
              "print(r.meta['loop'], sum(stats.cache_misses.values()), sum(stats.cache_hits.values()))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # the first may fill the cache; under pytest-xdist another worker's first run may write it at the same
    # time (a review), so up to three: a cache that never serves a fresh process still fails
    for attempt in range(3):
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                              timeout=600, cwd=ROOT)
        assert done.returncode == 0, done.stderr
        loop, misses, hits = done.stdout.split()
        if attempt > 0 and int(misses) == 0:
            break
    assert loop == "compiled"
    assert int(misses) == 0 and int(hits) >= 1  # loaded, not compiled
