"""Cost of the testbed as ratios to bare ``mj_step`` of models/hydro3dof.xml, measured in one process.

    python scripts/bench.py            # ~7 min on 2 idle cores: 20 s runs at 10 ms and at the paper's rate
    python scripts/bench.py --quick    # ~90 s: 2 s runs at the paper's rate, fewer repeats, 1 s of video

Sections:
1. the plant alone, each engine (python reference callback, native numba cfunc), stepped in
   ``nstep`` batches like bare stepping, and one ``plant.step(1)`` call per physics step
   (what a controller at the paper's rate costs the loop), and ``plant.replay`` of a command per
   10 steps (the identification's replay of a 1 kHz log);
2. a full run (``simulate``, outputs off, the compiled loop where it applies) of each
   registered paper controller at 10 ms and at the paper's rate (1e-4 s, one control update
   per physics step), as the ratio of its wall time to bare stepping of the same number of
   physics steps; the line says which loop and engine ran;
2b. the continuous-time mode (``--continuous --preset paper``), the same ratio to bare ``mj_step`` at
   its own step (1.25e-5 s);
2c. a fresh process's cold start to the end of a short run (numba's cache warm);
3. the logging (rerun .rrd) and video overheads of one 20 s run, where hydromj.outputs.recording and
   hydromj.outputs.video exist, as ratios to bare stepping of that run;
4. the Gymnasium environment (hydromj.envs) at 10 ms: env steps per second of one env and of a
   sync vector of 8 (direct valve actions, and a zero residual on BSMC), as the ratio of the wall
   time to bare stepping of the same physics steps;
5. the three-panel video of ``--ctrl all`` (640x480 per panel, 30 fps): the renderer (worker processes,
   an unchanged panel not rendered again) against one process rendering every panel in every frame, wall and CPU
   time of the whole 20 s video (``--panels-seconds``; quick: a 3 s clip, whose worker start-up weighs
   more), including the worker processes' CPU time. This section alone takes ~3 min.

Timings take the best of a few repeats (the least disturbed by other processes).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import mujoco

from ..controllers import PAPER_CONTROLLERS, make_controller
from ..controllers.nominal import NominalModel
from ..params import PlantConfig
from ..physics.plant import ENGINES, MODELS_DIR, Plant, load_model
from ..scenarios import get_scenario
from ..sim.simulator import simulate
from .common import OneLineParser, UsageError, positive_float

ROOT = Path(__file__).resolve().parents[2]

MODEL = MODELS_DIR / "hydro3dof.xml"
PAPER_DT = 1e-4


def best_time(fn, repeats: int, clock=time.perf_counter) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def clip_run(result, seconds: float):
    """The first ``seconds`` of a run (for a short video)."""
    import dataclasses

    keep = result.time <= seconds + 1e-9
    arrays = {k: getattr(result, k)[keep] for k in result.SERIES}
    return dataclasses.replace(result, signals={k: v[keep] for k, v in result.signals.items()}, **arrays)


class Baseline:
    """Bare stepping's cost per step: measured anew at each call, next to the run it divides, and the fastest of
    this process's measurements returned. Load from other processes only slows a measurement; a slowed
    baseline had read a full run as cheaper than bare stepping (0.77x)."""

    def __init__(self, measure):
        self._measure = measure
        self.measured: list[float] = []

    def __call__(self) -> float:
        self.measured.append(float(self._measure()))
        return min(self.measured)


def continuous_section(repeats: int, batch: int, duration: float) -> None:
    """Section 2b: the continuous-time mode (``--continuous``: every paper-form law active, the controller at
    every physics step of CONTINUOUS_DT), as the ratio of its time to bare mj_step at that same step. Both are
    measured in this process's CPU time (single-threaded work), which other processes on a shared machine
    disturb far less than wall time."""
    from ..sim.continuous import CONTINUOUS_DT, continuous_config

    model = load_model(MODEL)
    model.opt.timestep = CONTINUOUS_DT
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 100)

    def measure() -> float:
        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)
        try:
            return best_time(lambda: mujoco.mj_step(model, data, batch), repeats, time.process_time) / batch
        finally:
            mujoco.set_mjcb_control(previous)

    bare_step = Baseline(measure)

    bare = bare_step()
    cfg = continuous_config()
    scenario = get_scenario("sim")
    print(f"\n2b. continuous mode (--continuous --preset paper: controller and physics every {CONTINUOUS_DT:g} s), "
          f"{duration:g} s of '{scenario.name}', ratio to bare mj_step at {CONTINUOUS_DT:g} s ({bare * 1e6:.2f} us/step), "
          "CPU time")
    plant = Plant(cfg, MODEL)
    nominal = NominalModel.from_config(cfg)
    for name in PAPER_CONTROLLERS:
        out = {}

        def run(seconds=duration):
            controller = make_controller(name, nominal, cfg.sim.controller_dt, preset="paper")
            out["r"] = simulate(controller, scenario, cfg, duration=seconds, plant=plant)

        run(0.05)  # warm-up (JIT, caches)
        wall = best_time(run, max(1, repeats // 2), time.process_time)
        bare = bare_step()  # again, next to the run, and the fastest so far: load only slows a measurement
        r = out["r"]
        nphys = int(round(float(r.time[-1]) / CONTINUOUS_DT)) if len(r.time) else 0
        ratio = wall / (nphys * bare) if nphys else float("nan")
        status = "" if r.status == "ok" else f"  [{r.status}: {r.message}]"
        print(f"   {r.label:<58}{wall:8.2f} s CPU {ratio:6.2f}x   ({r.meta.get('loop', 'python')} loop){status}")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:  # platform.processor() is often empty on Linux
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import numba

        nb = numba.__version__
    except ImportError:
        nb = "absent"
    return (f"{cpu}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}; Python "
            f"{platform.python_version()}, MuJoCo {mujoco.__version__}, numba {nb}")


def main(argv=None) -> int:
    # the module docstring's sections, as the help's epilog (plain text: no ``markup``); nothing is written to disk
    doc = __doc__.replace("``", "")
    sections = doc[doc.index("Sections:"):].strip()
    about = textwrap.fill(doc.splitlines()[0] + " Prints its tables; writes no file (the video sections render in a "
                          "temporary folder, off-screen through EGL).", 78)
    ap = OneLineParser(prog="bench.py", description=about, epilog=sections,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short paper-rate runs and fewer repeats (about 90 s on 2 idle cores, against about 7 min)")
    ap.add_argument("--paper-duration", type=positive_float, help="seconds simulated at the paper's rate (default 20, quick 2)")
    ap.add_argument("--video-seconds", type=positive_float, default=None,
                    help="seconds of the run rendered for the video overhead (default 2, quick 1)")
    ap.add_argument("--panels-seconds", type=positive_float, default=None,
                    help="seconds of the three-panel video rendered in section 5 (default 20, quick 3)")
    try:
        args = ap.parse_args(argv)
    except UsageError as exc:
        print(f"bench.py: error: {exc}", file=sys.stderr)
        return 2
    args.video_seconds = args.video_seconds or (1.0 if args.quick else 2.0)
    repeats = 3 if args.quick else 5
    batch = 20000 if args.quick else 50000
    paper_duration = args.paper_duration or (2.0 if args.quick else 20.0)

    print(f"bench: {machine()}")
    print(f"model {MODEL.relative_to(ROOT)}, physics dt {PlantConfig().sim.physics_dt:g} s; ratios are to bare "
          f"mj_step of the same model (no callback), best of {repeats}")

    # ---------------------------------------------------------------- bare stepping
    model = load_model(MODEL)
    data = mujoco.MjData(model)
    mujoco.set_mjcb_control(None)
    mujoco.mj_step(model, data, 100)

    def measure() -> float:
        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)
        try:
            return best_time(lambda: mujoco.mj_step(model, data, batch), repeats) / batch
        finally:
            mujoco.set_mjcb_control(previous)

    bare_step = Baseline(measure)

    bare = bare_step()
    print(f"\n1. plant alone ({batch} steps a batch)")
    print(f"   {'bare mj_step':<34}{bare * 1e6:8.2f} us/step   1.00x")

    # ---------------------------------------------------------------- plant per engine
    for engine in ENGINES:
        plant = Plant(model_path=MODEL, engine=engine)
        if plant.engine != engine:
            print(f"   plant, {engine} engine: not available")
            continue
        # gentle commands that keep the arm away from the folded-upright pose for the whole timing, where
        # joint 1's inertia vanishes and its oil column's mode outruns the 1e-4 s step (README, Speed)
        plant.set_valve_commands([0.3, -0.3, 0.0])
        plant.step(100)
        per = best_time(lambda: plant.step(batch), repeats) / batch
        n1 = batch // 10

        def single():
            for _ in range(n1):
                plant.step(1)

        per1 = best_time(single, repeats) / n1
        print(f"   {'plant, ' + engine + ' engine':<34}{per * 1e6:8.2f} us/step {per / bare:6.2f}x"
              f"   (one step(1) a step: {per1 * 1e6:.2f} us, {per1 / bare:.2f}x)")
        # the identification's replay: a logged command every 10 steps (a 1 kHz log), outputs read after each
        held = [[0.3, -0.3, 0.0], [-0.3, 0.3, 0.0]] * max(1, n1 // 20)
        per_replay = best_time(lambda: plant.replay(held, 10), repeats) / (10 * len(held))
        print(f"   {'  replay, a command per 10 steps':<34}{per_replay * 1e6:8.2f} us/step {per_replay / bare:6.2f}x")
    mujoco.set_mjcb_control(None)

    # ---------------------------------------------------------------- full runs
    scenario = get_scenario("sim")
    print(f"\n2. full runs of scenario '{scenario.name}' (simulate, outputs off), "
          "ratio to bare stepping of as many physics steps")
    if not PAPER_CONTROLLERS:
        print("   no paper controllers registered")
    results = {}
    for name in PAPER_CONTROLLERS:
        for ctrl_dt, duration, reps in ((1e-2, 20.0, repeats), (PAPER_DT, paper_duration, 1)):
            cfg = PlantConfig().replace(**{"sim.ctrl_dt": ctrl_dt})
            plant = Plant(cfg, MODEL)
            nominal = NominalModel.from_config(cfg)
            out = {}

            def run(seconds=duration):
                controller = make_controller(name, nominal, ctrl_dt)
                out["r"] = simulate(controller, scenario, cfg, duration=seconds, plant=plant)

            run(min(duration, 0.5))  # warm-up (JIT, caches)
            wall = best_time(run, reps)
            bare = bare_step()  # again, next to the run, and the fastest so far: load only slows a measurement
            r = out["r"]
            nphys = int(round(float(r.time[-1]) / cfg.sim.physics_dt)) if len(r.time) else 0
            ratio = wall / (nphys * bare) if nphys else float("nan")
            per_ctrl = wall / max(len(r.time), 1)
            label = f"{name} at {ctrl_dt * 1e3:g} ms, {duration:g} s"
            status = "" if r.status == "ok" else f"  [{r.status}: {r.message}]"
            print(f"   {label:<34}{wall:8.2f} s   {ratio:6.2f}x   ({per_ctrl * 1e6:.1f} us per control step,"
                  f" {r.meta.get('loop', 'python')} loop, {plant.engine} engine){status}")
            if ctrl_dt == 1e-2:
                results[name] = r

    # ---------------------------------------------------------------- continuous mode
    continuous_section(repeats, batch, min(paper_duration, 5.0))

    # ---------------------------------------------------------------- a fresh process
    cold_start_section()

    # ---------------------------------------------------------------- outputs

    print("\n3. outputs of one 20 s run at 10 ms (ratio to bare stepping of its 200000 physics steps)")
    bare = bare_step()
    sample = results.get("absmc") or next(iter(results.values()), None)
    ref_steps = 20.0 / PlantConfig().sim.physics_dt
    with tempfile.TemporaryDirectory() as tmp:
        if sample is None:
            print("   no run to record")
        else:
            t0 = time.perf_counter()
            sample.save(Path(tmp) / "run")
            save = time.perf_counter() - t0
            print(f"   {'save series.npz + metrics.json':<34}{save:8.2f} s   {save / (ref_steps * bare):6.2f}x")
            try:
                from ..outputs import recording
            except Exception as exc:  # another part of the project; may be absent
                print(f"   {'rerun recording':<34}not available ({type(exc).__name__})")
            else:
                try:
                    t0 = time.perf_counter()
                    recording.save_rrd(sample, Path(tmp) / "run.rrd")
                    rrd = time.perf_counter() - t0
                    print(f"   {'rerun recording (.rrd)':<34}{rrd:8.2f} s   {rrd / (ref_steps * bare):6.2f}x")
                except Exception as exc:
                    print(f"   {'rerun recording':<34}failed: {type(exc).__name__}: {str(exc).splitlines()[0]}")
            try:
                from ..outputs import video
            except Exception as exc:
                print(f"   {'video':<34}not available ({type(exc).__name__})")
            else:
                clip = args.video_seconds
                try:
                    short = clip_run(sample, clip)
                    t0 = time.perf_counter()
                    video.render_video(short, Path(tmp) / "run.mp4")
                    vid = (time.perf_counter() - t0) * 20.0 / clip
                    print(f"   {'video (.mp4, defaults)':<34}{vid:8.2f} s   {vid / (ref_steps * bare):6.2f}x"
                          f"   (a {clip:g} s clip rendered, scaled to 20 s)")
                except Exception as exc:
                    print(f"   {'video':<34}failed: {type(exc).__name__}: {str(exc).splitlines()[0]}")

    # ---------------------------------------------------------------- gymnasium environment
    env_section(bare_step, repeats)

    # ---------------------------------------------------------------- the three-panel video
    seconds = args.panels_seconds or (3.0 if args.quick else 20.0)
    print(f"\n5. three-panel video of --ctrl all, 640x480 a panel, 30 fps, {seconds:g} s of it")
    if len(results) < 2:
        print("   fewer than two runs")
        return 0
    clips = {n: clip_run(r, seconds) for n, r in results.items()}
    with tempfile.TemporaryDirectory() as tmp:
        from ..outputs import video

        def legacy():
            legacy_video(clips, Path(tmp) / "legacy.mp4")

        def current():
            video.render_video(clips, Path(tmp) / "current.mp4")

        timings, cpus = {}, {}
        for name, fn in (("one process, every panel each frame", legacy), ("worker processes (defaults)", current)):
            wall, cpu = best_wall_cpu(fn, 1)
            timings[name], cpus[name] = wall, cpu
            print(f"   {name:<34}{wall:8.2f} s   (CPU {cpu:.1f} s; "
                  f"{len(video.frame_times(next(iter(clips.values())).time, 30.0)) * len(clips) / wall:.1f} "
                  "panel frames/s)")
        first, second = timings.values()
        cpu_first, cpu_second = cpus.values()
        print(f"   {'speed-up':<34}{first / second:8.2f}x wall, {cpu_first / cpu_second:.2f}x CPU  ({os.cpu_count()} CPUs; "
              f"{video.default_workers(int(seconds * 30) + 1)} worker processes)")
    return 0


def cold_start_section() -> None:
    """A fresh process: imports, plant, kernels from numba's cache and a 0.01 s paper-rate ABSMC run (the
    timing tests/test_compiled.py used to assert; here it is measured, the second of two processes)."""
    import subprocess

    script = ("import time; t0 = time.perf_counter()\n"
              "from hydromj import PlantConfig, simulate, get_scenario\n"
              "cfg = PlantConfig().replace(**{'sim.ctrl_dt': 1e-4})\n"
              "r = simulate('absmc', get_scenario('sim'), cfg, duration=0.01)\n"
              "print(time.perf_counter() - t0)\n")
    seconds = None
    for _ in range(2):  # the first may fill the cache
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
        seconds = float(done.stdout.split()[-1]) if done.returncode == 0 else None
    print("\n2c. cold start: a fresh process from its script's first line (after the interpreter's own start-up) to the "
          "end of a 0.01 s paper-rate ABSMC run (imports, plant, kernels from numba's cache)")
    print(f"   {'fresh process (second of two)':<34}" + (f"{seconds:8.2f} s" if seconds is not None else "failed"))


def env_section(bare_step, repeats: int, seconds: float = 2.0) -> None:
    """Section 4: env steps/s at 10 ms, one env and a sync vector of 8, as ratios to bare stepping."""
    try:
        import gymnasium as gym
        import numpy as np

        from .. import envs  # noqa: F401 - registers the ids
    except Exception as exc:  # another part of the project; may be absent
        print(f"\n4. gymnasium environment: not available ({type(exc).__name__}: {exc})")
        return
    print(f"\n4. gymnasium environment 'hydromj/HydroArm-v0', {seconds:g} s episodes at 10 ms "
          "(ratio to bare stepping of as many physics steps)")
    for base in (None, "bsmc"):
        for num_envs in (1, 8):
            env = (gym.make("hydromj/HydroArm-v0", base=base, duration=seconds).unwrapped if num_envs == 1 else
                   gym.make_vec("hydromj/HydroArm-v0", num_envs=num_envs, vectorization_mode="sync", base=base,
                                duration=seconds))
            steps = int(round(seconds / 0.01))
            action = np.zeros((num_envs, 3) if num_envs > 1 else 3, np.float32)

            def episode():
                env.reset(seed=0)
                for _ in range(steps):
                    env.step(action)

            episode()  # warm-up
            wall = best_time(episode, repeats)
            bare = bare_step()  # again, next to the run, and the fastest so far: load only slows a measurement
            substeps = int(round(0.01 / PlantConfig().sim.physics_dt))
            ratio = wall / (steps * num_envs * substeps * bare)
            label = (f"{'one env' if num_envs == 1 else f'sync vector of {num_envs}'}, "
                     f"{'zero residual on ' + base if base else 'direct actions'}")
            print(f"   {label:<40}{steps * num_envs / wall:6.0f} env steps/s {ratio:6.2f}x"
                  f"   ({wall / steps * 1e6:.0f} us per {'vector ' if num_envs > 1 else ''}step)")
            env.close()


def best_wall_cpu(fn, repeats: int) -> tuple[float, float]:
    """Best wall time of ``fn`` and the CPU time (this process and its children) of that repeat."""
    import resource

    best = (float("inf"), float("nan"))
    for _ in range(repeats):
        r0, c0, t0 = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        fn()
        wall = time.perf_counter() - t0
        r1, c1 = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = sum(getattr(b, f) - getattr(a, f) for a, b in ((r0, r1), (c0, c1)) for f in ("ru_utime", "ru_stime"))
        if wall < best[0]:
            best = (wall, cpu)
    return best


def legacy_video(runs: dict, path: Path, width: int = 640, height: int = 480, fps: float = 30.0) -> None:
    """The video as it was made before issue 13, for the ratio: one process, every panel of every frame
    rendered whole (fixed iso camera, MuJoCo's overlay text)."""
    import numpy as np

    from ..outputs import video

    mediapy = video._ensure_ffmpeg()
    first = next(iter(runs.values()))
    times = video.frame_times(first.time, fps)
    tracks = []
    for name, r in runs.items():
        at = np.clip(times, r.time[0], r.time[-1])
        tracks.append((name, at, video.sample(r.time, r.position, at), video.sample(r.time, r.reference, at)))
    with video.ArmRenderer(video.Replay(video.run_config(first)), width, height, "iso") as renderer, \
            mediapy.VideoWriter(path, shape=(height, width * len(runs)), fps=fps,
                                ffmpeg_args=["-preset", "veryfast"]) as writer:
        for k in range(len(times)):
            writer.add_image(np.concatenate([renderer._render_full(q[k], qr[k], name.upper(), f"t = {at[k]:5.2f} s")
                                             for name, at, q, qr in tracks], axis=1))

