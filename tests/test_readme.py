"""Every command in the README's code blocks runs as written (with short durations, into temporary folders).

Commands are the lines of the ```bash blocks (a trailing ``# comment`` dropped, ``&&`` chains split).
A simulation gets ``--duration 0.3`` (replacing the README's), ``--out`` into a temporary folder and
``--quiet``; a study gets ``--duration 0.1 --serial --no-plot``. Skipped, with the reason as the skip
message: ``pip install`` (installs packages) and ``python -m pytest`` (the suite itself). The ```python
block runs with its durations shortened; the ```toml block must load as a config.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from hydromj.params import load_config

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)
SKIP = {"pip": "installs packages", "python -m pytest": "runs this test suite itself"}


def blocks(language: str) -> list[str]:
    return [body for lang, body in BLOCK.findall(README) if lang == language]


def readme_commands() -> list[tuple[str, str]]:
    """(command, the README's comment on it) for every command of the bash blocks."""
    out = []
    for body in blocks("bash"):
        for line in body.splitlines():
            command, comment = (re.split(r"\s+#\s*", line, maxsplit=1) + [""])[:2]  # a shell comment
            for part in command.split("&&"):
                if part.strip():
                    out.append((part.strip(), comment.strip()))
    return out


COMMANDS = readme_commands()


def shortened(words: list[str], tmp_path: Path) -> list[str]:
    """The command with a short duration, a temporary --out and no progress bars."""
    words = list(words)
    script = Path(words[1]).name
    if "--help" in words:
        return words
    if "--duration" in words:
        i = words.index("--duration")
        del words[i:i + 2]
    if script == "run.py":
        words += ["--duration", "0.3", "--quiet"]
    elif script == "sweep.py":
        words += ["--duration", "0.1", "--serial", "--no-plot", "--quiet"]
    elif script == "benchmark.py":  # one short case of the suite, in this process
        words += ["--cases", "tool_force", "--serial", "--no-plot", "--quiet"]
    if "--out" not in words:
        words += ["--out", str(tmp_path / "out")]
    return words


def test_the_readme_has_the_commands_it_documents():
    scripts = {Path(shlex.split(c)[1]).name for c, _ in COMMANDS if c.startswith("python scripts/")}
    assert {"run.py", "sweep.py"} <= scripts
    assert any("examples/my_rig.toml" in c for c, _ in COMMANDS)
    assert any("examples/my_controller.py:MyController" in c for c, _ in COMMANDS)


@pytest.mark.parametrize("command, comment", COMMANDS, ids=[c for c, _ in COMMANDS])
def test_readme_command_runs(command, comment, tmp_path):
    for prefix, reason in SKIP.items():
        if command.startswith(prefix):
            pytest.skip(reason)
    words = shlex.split(command)
    assert words[0] == "python" and words[1].startswith("scripts/"), command
    proc = subprocess.run([sys.executable, *shortened(words, tmp_path)[1:]], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    if "diverges" in comment:  # the README says so: the run stops with a message and exit status 1
        assert proc.returncode == 1 and "diverged" in proc.stderr, proc.stderr
    else:
        assert proc.returncode == 0, proc.stderr
    if Path(words[1]).name == "sweep.py":
        assert "| controller | leakage_scale | payload.newtons | friction.enabled | status |" in proc.stdout  # the table


#: Python blocks that need what the project does not install (shown for users of that package).
NOT_RUN = ("stable_baselines3",)


@pytest.mark.parametrize("index", range(len(blocks("python"))))
def test_readme_python_example_runs(index):
    code = blocks("python")[index]
    if any(name in code for name in NOT_RUN):
        pytest.skip("needs a package the project does not depend on (the README says it is not run)")
    code = re.sub(r"duration=\d+(\.\d*)?", "duration=0.3", code)
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    if "simulate(" in code:
        assert "rms_error_after_1s_deg" in proc.stdout
    if "HydroArm-v0" in code and "env.step" in code:  # issue 20 item 18: a newcomer sees returns and why
        assert re.search(r"return -?[\d.e+]+ after \d+ steps: .*\(joint \d\)", proc.stdout), proc.stdout
        quoted = re.search(r"\(here first\s+`([^`]+)`\)", README)  # what the README says the first episode prints
        assert quoted and f": {' '.join(quoted.group(1).split())}\n" in proc.stdout.split("\n", 1)[0] + "\n", \
            (quoted and quoted.group(1), proc.stdout)


def test_readme_config_example_loads(tmp_path):
    for i, body in enumerate(blocks("toml")):
        path = tmp_path / f"{i}.toml"
        path.write_text(body)
        load_config(path)


def test_every_dependency_is_named_in_the_readme_with_its_reason():
    """The brief: a package beyond the fixed set is added only where it earns its place, said in the README. The
    fixed set is named in the section's first line; every other package as `name`, then (after an optional
    parenthesis) a colon and its reason."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = list(project["dependencies"]) + [d for group in project["optional-dependencies"].values() for d in group]
    section = README.split("## Dependencies\n", 1)[1].split("\n## ", 1)[0]
    first = section.strip().splitlines()[0]
    fixed = {"mujoco", "numpy", "scipy", "mediapy", "rerun-sdk", "pytest"}
    for requirement in names:
        name = re.split(r"[\[<>=!~ ]", requirement, maxsplit=1)[0]
        if name in fixed:
            assert re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", first), f"{name} is not in the fixed set's line"
            continue
        reason = re.search(rf"`{re.escape(name)}(\[[^\]]*\])?`( \([^)]*\))?: \S", section)
        assert reason, f"{name} is a dependency the README's Dependencies do not name with its reason"
