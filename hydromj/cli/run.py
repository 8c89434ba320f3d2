"""Command line of ``scripts/run.py``: run controllers on a scenario, print and save the results.

Bad input (an unknown controller, a negative payload, a broken config file, a
missing model...) is reported in one line with exit status 2 before anything is
written. A run that diverges keeps what it logged, says where, and exits 1.

A run is written into a fresh hidden folder next to ``--out`` and moved into
place when it is done, replacing an earlier run there (a folder holding
``metrics.json`` or ``summary.json``); a folder holding anything else is refused.
A run that fails leaves nothing; Ctrl-C is one line, exit 130, and keeps the
controllers' runs that had finished.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import textwrap
from pathlib import Path
from typing import Sequence

os.environ.setdefault("MUJOCO_GL", "egl")  # off-screen rendering for --video (hydromj.outputs.video also falls back to osmesa)

from ..controllers import PAPER_CONTROLLERS, ControllerLoadError, canonical_name, check_controller, controller_class
from ..params import MAX_CTRL_DT, MAX_PAYLOAD_N, ConfigError, PlantConfig, load_config, read_toml, read_toml_section
from ..physics.plant import DEFAULT_MODEL, ENGINES, ModelError, Plant, joint_ranges, load_model, start_pose_problem
from ..scenarios import SCENARIOS, get_scenario, parse_payload_schedule
from ..sim.metrics import VALVE_LIMIT_NOTICE
from ..sim.simulator import RAD2DEG, ControllerError, RunResult, RunTooLarge, reference_range_problem, simulate
from ..sim.result import wrenches_text
from ..outputs.style import ordered_names
from ..controllers.nominal import NominalModel
from ..sim import simulator
from ..sim.run_folder import (STAGING_MARKER, FolderBusy, Staging, adopt, out_folder_problem, snapshot,  # noqa: F401
                              stops_held)
from .common import (stop_on_signals, stop_words)
from .run_table import TABLE_KEY, format_forms, format_table, write_summary  # noqa: F401 (this command's output)
from ..outputs.report import load_text
from .run_outputs import MAX_FPS, check_output_args, publish
from .common import (CompileTicker, EXIT_INTERRUPTED, MAX_DURATION_S, MIN_CONTROL_PERIODS, OneLineParser, UsageError,  # noqa: F401
                     check_duration, check_out_folder, nonneg_int, payload_newtons, positive_float, positive_int,
                     progress_bar)

REPO_ROOT = Path(__file__).resolve().parents[2]
RENDERS = REPO_ROOT / "renders"

def _schedule_words(name: str) -> str:
    """A scenario's payload schedule in words: '20 N, then 40/0/30/20 N at 4/8/12/16 s', or '0 N'."""
    sched = get_scenario(name).payload_schedule
    first = f"{sched[0][1]:g} N"
    if len(sched) == 1:
        return first
    return (f"{first}, then {'/'.join(f'{n:g}' for _, n in sched[1:])} N at "
            f"{'/'.join(f'{t:g}' for t, _ in sched[1:])} s")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="run.py",
        description="Simulate the 3-DOF electro-hydraulic arm under PID, BSMC or ABSMC and report tracking.",
        epilog="Examples:\n"
               "  python scripts/run.py --ctrl abmsc --payload 20\n"
               "  python scripts/run.py --ctrl all --scenario exp --payload 20 --duration 10\n"
               "  python scripts/run.py --ctrl bsmc --ctrl-dt 1e-4 --duration 2\n"
               "  python scripts/run.py --ctrl examples/my_controller.py:MyController\n"
               "Outputs go to --out (default renders/<scenario>_<ctrl>_<payload>_<rate>/):\n"
               "  series.npz (time series, SI units) and metrics.json (per-joint metrics, metadata).\n"
               "  The run is written into a fresh folder and moved into place when done, replacing an\n"
               "  earlier run's folder only when every file in it is one a run wrote (its manifest\n"
               "  .hydromj-manifest.json lists them); an --out holding anything else, or a symbolic link\n"
               "  (not followed), is refused, and so is an --out another run.py is writing. Ctrl-C exits\n"
               "  130 and SIGTERM 143, both keeping the runs that had finished; a later run removes the\n"
               "  staging folders a killed run left.\n"
               f"Limits: --payload up to {MAX_PAYLOAD_N:g} N, --duration up to {MAX_DURATION_S:g} s and at least\n"
               f"  {MIN_CONTROL_PERIODS} control periods, --ctrl-dt up to {MAX_CTRL_DT:g} s, --fps up to {MAX_FPS:g}.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--ctrl", default="absmc",
                   help="pid, bsmc, absmc (or abmsc), all (the three on one scenario), "
                        "or a user controller as path/file.py:ClassName or module:ClassName (default: absmc)")
    p.add_argument("--scenario", default="sim", metavar="NAME|FILE",
                   help=f"sim: Section 4.1 with its payload schedule ({_schedule_words('sim')}); "
                        f"exp: Section 4.2, payload {_schedule_words('exp')} unless --payload; a library name "
                        "(exp_fast, exp_large, step, pick_place, tool_force, chirp, multisine); or a scenario "
                        "file FILE.toml (reference, events, payload, duration) or FILE.csv "
                        "(time,q1_deg,q2_deg,q3_deg) (default: sim)")
    load = p.add_mutually_exclusive_group()
    load.add_argument("--payload", type=payload_newtons, metavar="N",
                      help="constant payload in newtons, overriding the scenario's schedule")
    load.add_argument("--payload-schedule", metavar="T:N,...",
                      help="payload schedule as time_s:newtons pairs, e.g. 0:0,5:20,10:40")
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="simulated seconds (default: the scenario's own, 20 for sim and exp)")
    p.add_argument("--ctrl-dt", type=positive_float, metavar="S",
                   help="control period in s: 0.01 is the rig's rate (default), 1e-4 the paper's simulation")
    p.add_argument("--continuous", action="store_true",
                   help="continuous-time mode, the paper's simulation: controller and physics at every "
                        "1.25e-5 s step, logged every --ctrl-dt (default 1e-4 s)")
    p.add_argument("--preset", help="controller gain preset (default: chosen for the control rate; "
                                    "'paper' is Table 2 verbatim)")
    p.add_argument("--config", metavar="FILE.toml", help="TOML file over the Table 1 defaults "
                                                         "(plant sections, and [controller.<name>] gains)")
    p.add_argument("--model", default=str(DEFAULT_MODEL), metavar="FILE.xml",
                   help="MJCF model of the arm (default: models/scene.xml): its bodies, joints, visuals and "
                        "contacts; link lengths, masses, the linkage's d0-d2, friction and the physics step come "
                        "from the config ([arm], [friction], [sim]), one source of truth with the nominal model")
    p.add_argument("--out", metavar="DIR", help="run folder (default: a named folder under renders/)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of every random source (default: 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--engine", choices=ENGINES, default="native",
                   help="hydraulics callback: native (numba, compiled; falls back to python with a warning "
                        "where it cannot run) or python (the readable reference) (default: native)")
    shown = p.add_argument_group("outputs after the run (replayed from the saved series)")
    shown.add_argument("--rerun", action="store_true", help="save a Rerun recording <run folder>/run.rrd")
    shown.add_argument("--rerun-spawn", action="store_true", help="stream the recording to a newly spawned Rerun viewer")
    shown.add_argument("--rerun-connect", metavar="ADDR",
                       help="stream the recording to a running viewer (HOST:PORT or rerun+http://HOST:PORT/proxy)")
    shown.add_argument("--video", action="store_true",
                       help="render <run folder>/run.mp4 (off-screen, MUJOCO_GL=egl by default; "
                            "with --ctrl all the controllers side by side)")
    shown.add_argument("--camera", help="video camera: front, side, iso or free (default: iso)")
    shown.add_argument("--width", type=positive_int, help="video width per panel in pixels (default: 640)")
    shown.add_argument("--height", type=positive_int, help="video height in pixels (default: 480)")
    shown.add_argument("--fps", type=positive_float, help=f"video frame rate, at most {MAX_FPS:g} (default: 30)")
    shown.add_argument("--shadows", action="store_true", help="video with shadows and reflections (slower)")
    shown.add_argument("--report", action="store_true",
                       help="write figures like the paper's (Figs. 4-8 for sim, Figs. 10-14 for exp) and report.md "
                            "into the run folder")
    return p


@dataclasses.dataclass
class RunPlan:
    """Everything validated, nothing written yet."""

    controllers: list[str]
    config: PlantConfig
    scenario_name: str
    duration: float
    payload_schedule: tuple | None
    gains: dict[str, dict]
    preset: str | None
    out: Path
    seed: int
    model: Path
    engine: str = "native"
    config_file: str | None = None  # the --config the plant's values came from, for the run's banner


def _default_out(ctrl: str, scenario: str, payload_label: str, ctrl_dt: float, preset: str | None = None) -> Path:
    try:  # the name the table prints
        label = controller_class(ctrl).name if ":" in ctrl else canonical_name(ctrl)
    except ControllerLoadError:
        label = canonical_name(ctrl).split(":")[-1]
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in Path(label).name)
    rate = f"{ctrl_dt * 1e3:g}ms"
    suffix = f"_{preset}" if preset else ""  # a named preset gets its own folder, not the default's
    return RENDERS / f"{scenario}_{safe}_{payload_label}_{rate}{suffix}"


def _config_tables(path) -> dict:
    """The top-level tables of a config file (already validated by load_config), or {} without one."""
    return {} if path is None else read_toml(path, "config file")


def plan_from_args(args: argparse.Namespace) -> RunPlan:
    """Validate every input; raise UsageError with a one-line message."""
    try:
        config = load_config(args.config)
        controller_tables = read_toml_section(args.config, "controller")
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    if getattr(args, "continuous", False):
        from ..sim.continuous import LOG_DT, continuous_config

        try:
            config = continuous_config(config, log_dt=args.ctrl_dt if args.ctrl_dt is not None else LOG_DT)
        except ConfigError as exc:
            raise UsageError(f"--continuous: {exc}") from None
    elif args.ctrl_dt is not None:
        try:
            config = config.replace(**{"sim.ctrl_dt": args.ctrl_dt})
        except ConfigError as exc:
            raise UsageError(f"--ctrl-dt: {exc}") from None
    model = Path(args.model)
    try:
        arm_model = load_model(model)  # a malformed model is bad input, found before anything is written
        joint_ranges(arm_model)  # and one without the arm's joints (a user's --model)
    except ModelError as exc:
        raise UsageError(str(exc)) from None
    try:
        scenario = get_scenario(args.scenario)
    except ValueError as exc:  # an unknown name, or a scenario file's one line (ConfigError)
        raise UsageError(str(exc) if isinstance(exc, ConfigError) else f"--scenario: {exc}") from None
    start = start_pose_problem(arm_model, scenario.reference(0.0).position)
    if start:  # the run starts at the reference's first pose, which the model must allow
        raise UsageError(f"{model}: the scenario '{args.scenario}' starts outside the model's joint range: {start}")
    schedule = None
    payload_label = "sched" if len(scenario.payload_schedule) > 1 else f"{scenario.payload_schedule[0][1]:g}N"
    if args.payload is not None:
        schedule = ((0.0, args.payload),)
        payload_label = f"{args.payload:g}N"
    elif args.payload_schedule is not None:  # "" is an error, not the scenario's schedule
        try:
            schedule = parse_payload_schedule(args.payload_schedule)
        except ValueError as exc:
            raise UsageError(f"--payload-schedule: {exc}") from None
        payload_label = "custom"
    elif "payload" in _config_tables(args.config):
        # a [payload] table in the config file applies, even "newtons = 0"
        schedule = config.payload.schedule or ((0.0, config.payload.newtons),)
        payload_label = f"{schedule[0][1]:g}N" if len(schedule) == 1 else "custom"
    ctrl = args.ctrl
    names = ordered_names(PAPER_CONTROLLERS) if ctrl == "all" else [canonical_name(ctrl)]
    gains: dict[str, dict] = {}
    nominal = NominalModel.from_config(config)
    try:  # a user's controller takes its gains from [controller.<its name>], as a paper controller does
        user = {controller_class(n).name: n for n in names if ":" in n}
    except ControllerLoadError as exc:
        raise UsageError(str(exc)) from None
    for table_name, table in controller_tables.items():  # every table is checked, used or not
        try:
            cls = controller_class(user.get(table_name, table_name))
        except ControllerLoadError:
            raise UsageError(f"{args.config}: [controller.{table_name}]: unknown controller "
                             f"(choose from: {', '.join(PAPER_CONTROLLERS)})") from None
        if not isinstance(table, dict):
            raise UsageError(f"{args.config}: [controller.{table_name}] must be a table")
        try:  # the one check every door uses (sweep, ablation, endurance, the API)
            check_controller(user.get(table_name, table_name), nominal, config.sim.controller_dt, gains=table,
                             where=f"{args.config}: [controller.{table_name}]: ")
        except ControllerLoadError as exc:
            raise UsageError(str(exc)) from None
    for name in names:
        try:
            cls = controller_class(name)
        except ControllerLoadError as exc:
            raise UsageError(str(exc)) from None
        table = controller_tables.get(cls.name, {})
        if not isinstance(table, dict):
            raise UsageError(f"{args.config}: [controller.{cls.name}] must be a table")
        gains[name] = table
        preset = args.preset
        if preset is not None and preset not in cls.PRESETS:
            if ctrl == "all":
                preset = None  # a preset named for one controller leaves the others on their default
            else:
                raise UsageError(f"{cls.name}: unknown preset '{preset}' (choose from: {', '.join(cls.PRESETS)})")
        try:
            check_controller(name, nominal, config.sim.controller_dt, preset=preset, gains=table)  # builds, or says why
        except ControllerLoadError as exc:
            raise UsageError(str(exc)) from None
    duration = args.duration if args.duration is not None else scenario.duration
    check_duration(duration, config.sim.ctrl_dt)
    leaves = reference_range_problem(arm_model, scenario.reference, duration, config.sim.ctrl_dt)
    if leaves:  # simulate's rule, before anything is written (a run had ended in a relief-pressure failure)
        raise UsageError(f"{model}: the scenario '{args.scenario}': {leaves}")
    scenario_label = args.scenario if args.scenario in SCENARIOS else Path(args.scenario).stem  # a file: its stem
    out = Path(args.out) if args.out else _default_out(ctrl, scenario_label, payload_label, config.sim.ctrl_dt,
                                                       args.preset)
    if not args.out and config.sim.continuous:
        out = out.with_name(out.name + "_continuous")
    check_out_folder(out)
    return RunPlan(names, config, args.scenario, duration, schedule, gains, args.preset, out, args.seed, model,
                   engine=args.engine, config_file=args.config)


def _kernels_cached() -> bool:
    """Whether numba's disk cache holds the compiled run loop (else the first run compiles for seconds)."""
    from .. import _jit
    from ..sim import compiled_loop

    if not _jit.ENABLED:
        return True
    try:
        index = Path(compiled_loop._run_instants._cache._cache_file._index_path)
    except AttributeError:  # another numba's internals: say nothing rather than something wrong
        return True
    return any(index.parent.glob(f"{index.stem}.*.nbc"))  # compiled code, not just the (flushed) index


def execute(plan: RunPlan, quiet: bool = False, folder: Path | None = None,
            results: dict[str, RunResult] | None = None) -> dict[str, RunResult]:
    """Run every controller of the plan; save each run under ``folder`` (default ``plan.out``); return the
    results by controller name (also filled into ``results`` as each run finishes, when given)."""
    folder = plan.out if folder is None else Path(folder)
    scenario = get_scenario(plan.scenario_name)
    nominal = NominalModel.from_config(plan.config)
    results = {} if results is None else results
    ticker = None
    if not quiet and not _kernels_cached():
        print("compiling (first run only: the numba kernels, up to a minute on a busy machine; later runs "
              "start in about a second)...", flush=True)
        ticker = CompileTicker()
    try:
        plant = Plant(plan.config, plan.model, engine=plan.engine)
    except BaseException:
        if ticker is not None:
            ticker.stop()
        raise
    for name in plan.controllers:
        cls = controller_class(name)
        preset = plan.preset if (plan.preset in cls.PRESETS) else None
        controller = cls(nominal, plan.config.sim.controller_dt, preset=preset, **plan.gains[name])
        update, close = progress_bar(f"{controller.name} {plan.scenario_name}", quiet)
        if ticker is not None:  # the ticker runs until the first run's first progress update
            bar_update = update

            def update(done, total, _bar=bar_update, _ticker=ticker):
                _ticker.stop()
                _bar(done, total)
        try:
            result = simulate(controller, scenario, plan.config, duration=plan.duration,
                              payload_schedule=plan.payload_schedule, plant=plant, progress=update, seed=plan.seed)
        finally:
            if ticker is not None:
                ticker.stop()
            close()
        ticker = None
        result.save(folder / controller.name if len(plan.controllers) > 1 else folder)
        results[controller.name] = result
    if len(plan.controllers) > 1:
        write_summary(results, folder)
    return results


def describe(plan: RunPlan, results: dict[str, RunResult]) -> str:
    first = next(iter(results.values()))
    sched, later = first.payload_changes()  # what acted: a shortened run's later changes did not
    load = load_text(sched)
    load += f" ({later} later change{'s' if later > 1 else ''} after the run's end)" if later else ""
    wrenches = wrenches_text(first)
    load += f", {wrenches}" if wrenches else ""
    presets = ", ".join(f"{n}={r.meta['preset']}" for n, r in results.items())
    sim = plan.config.sim
    rate = (f"continuous mode (controller and physics every {sim.physics_dt:g} s, logged every {sim.ctrl_dt:g} s)"
            if sim.continuous else f"control every {sim.ctrl_dt * 1e3:g} ms")
    given = f", config {plan.config_file}" if plan.config_file else ""
    model = f", model {plan.model}" if Path(plan.model).resolve() != DEFAULT_MODEL.resolve() else ""
    return (f"scenario {plan.scenario_name}, payload {load}, duration {plan.duration:g} s, {rate}, "
            f"engine {first.meta['engine']}, presets {presets}{given}{model}")


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:  # e.g. `run.py ... | head`: stop quietly
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM outside a run (parsing, the outputs): one line
        word, code = stop_words(exc)
        print(f"run.py: {word}", file=sys.stderr)
        return code


def _main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        plan = plan_from_args(args)
        check_output_args(args, plan.model)
    except UsageError as exc:
        print(f"run.py: error: {exc}", file=sys.stderr)
        return 2
    with stop_on_signals():  # SIGTERM as Ctrl-C: one line, the staging folder removed (exit 143, Ctrl-C 130)
        return _locked(args, plan)


def _locked(args: argparse.Namespace, plan: RunPlan) -> int:
    replacing = plan.out.is_dir() and any(plan.out.iterdir())
    # Ctrl-C or SIGTERM is held while the staging folder is made and raised once it is, here, where the folder
    # can be removed: one arriving in the middle (a loaded machine stretches that) left it behind
    staging = None
    try:
        with stops_held():
            staging = Staging(plan.out)
            simulator.FATAL_CLEANUPS.append(staging.discard)  # a fatal MuJoCo error in the compiled loop exits at once
    except (FolderBusy, OSError) as exc:
        text = str(exc) if isinstance(exc, FolderBusy) else f"cannot create the run folder {plan.out}: {exc.strerror}"
        print(f"run.py: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        if staging is not None:
            simulator.FATAL_CLEANUPS.remove(staging.discard)
        return _nothing_saved(exc, staging)
    try:
        return _staged(args, plan, staging, replacing)
    finally:
        staging.release()


def _nothing_saved(stop: KeyboardInterrupt, staging: Staging | None = None) -> int:
    """A stop before anything was kept: the staging folder (if made) removed, one line, the stop's exit status."""
    if staging is not None:
        staging.discard()
    word, code = stop_words(stop)
    print(f"run.py: {word}; nothing saved", file=sys.stderr)
    return code


def _staged(args: argparse.Namespace, plan: RunPlan, staging: Staging, replacing: bool) -> int:
    """The runs and their outputs, written into ``staging`` and moved into place (the lock held)."""
    results: dict[str, RunResult] = {}
    try:
        try:
            if replacing:  # said even with --quiet (which silences progress, not what happens to files)
                print(f"replacing the earlier run in {plan.out} (with what run.py and report.py wrote there; "
                      "--out DIR keeps it)", file=sys.stderr)
            execute(plan, quiet=args.quiet, folder=staging.path, results=results)
        except KeyboardInterrupt as exc:
            word, code = stop_words(exc)
            if results:  # the controllers' runs that finished are kept, not one interrupted while saving
                for entry in staging.path.iterdir():
                    if entry.name not in results and entry.name != STAGING_MARKER:
                        shutil.rmtree(entry, ignore_errors=True)
                if len(plan.controllers) > 1:
                    write_summary(results, staging.path)
                staging.commit()
                print(f"run.py: {word}; kept the finished runs ({', '.join(results)}) in {plan.out}",
                      file=sys.stderr)
                return code
            return _nothing_saved(exc, staging)
        try:
            staging.commit()
        except KeyboardInterrupt as exc:
            # a stop that came while the commit held it is raised once the run is in place: say so (it was
            # "terminated" alone, as if nothing had been saved); one before the moves leaves the staging folder
            if staging.path.exists():
                return _nothing_saved(exc, staging)
            word, code = stop_words(exc)
            print(f"run.py: {word}; the runs are saved in {plan.out}, no outputs were made", file=sys.stderr)
            return code
    except (ModelError, ControllerError, RunTooLarge, OSError) as exc:
        staging.discard()
        text = (f"cannot write the run folder {plan.out}: {exc.strerror or exc}" if isinstance(exc, OSError)
                else str(exc))
        print(f"run.py: error: {text}", file=sys.stderr)
        return 2
    except BaseException:
        staging.discard()
        raise
    finally:
        simulator.FATAL_CLEANUPS.remove(staging.discard)
    print(describe(plan, results))
    print(format_table(results))
    print(format_forms(results))
    print(textwrap.fill(TABLE_KEY, width=118))
    status = 0
    for name, r in results.items():
        if r.status != "ok":
            said = r.message if r.message.startswith(r.status) else f"{r.status}: {r.message}"  # not twice
            print(f"{name}: {said} (kept {len(r.time)} logged samples)", file=sys.stderr)
            status = 1
    for name, r in results.items():
        at_limit = r.metrics()["valve_limit_fraction"]
        worst = max(range(3), key=lambda j: at_limit[j])
        if at_limit[worst] > VALVE_LIMIT_NOTICE:
            print(f"{name}: notice: the command sat at the {r.valve_limit:g} V valve limit {at_limit[worst]:.0%} "
                  f"of the run on joint {worst + 1}: the valves, not the controller, set the tracking", file=sys.stderr)
    later = next(iter(results.values())).events_after_end()
    if later:  # a shortened run that never meets the scenario's events (a tool force, a payload change)
        end = float(next(iter(results.values())).time[-1])
        print(f"run.py: notice: the run ends at {end:g} s, before {len(later)} of the scenario's events "
              f"(the first at {later[0]:g} s): a longer --duration runs them", file=sys.stderr)
    print(f"saved to {plan.out}")
    before = snapshot(plan.out)
    try:
        status = max(status, publish(args, plan.out, plan.model, results))
    except KeyboardInterrupt as exc:
        word, code = stop_words(exc)
        print(f"run.py: {word}; the runs are saved in {plan.out}, the outputs not finished are not",
              file=sys.stderr)
        return code
    finally:
        adopt(plan.out, "run.py", before)  # the recording, video and report are the run's files too
    return status


__all__ = ["main", "build_parser", "format_table", "RAD2DEG"]
