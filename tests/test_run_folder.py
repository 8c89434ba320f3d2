"""hydromj.sim.run_folder: a run folder is written whole or not at all, and never over a user's files."""

import json
import os
import socket
import subprocess
import sys

import pytest

from hydromj.sim.run_folder import (MANIFEST, STAGING_MARKER, FolderBusy, FolderLock, Staging, adopt,
                                    foreign_files, out_folder_problem, snapshot, stale_staging)


def _written_run(out, files=("metrics.json", "series.npz")):
    staging = Staging(out)
    for name in files:
        (staging.path / name).parent.mkdir(parents=True, exist_ok=True)
        (staging.path / name).write_text("run " + name)
    staging.commit()
    staging.release()
    return out


def test_commit_replaces_an_earlier_run_whole(tmp_path):
    out = _written_run(tmp_path / "run", ("summary.json", "pid/metrics.json"))
    assert out_folder_problem(out) == ""
    staging = Staging(out)
    assert staging.path.parent == tmp_path and staging.path.name.startswith(".run.partial-")
    (staging.path / "metrics.json").write_text("new")
    staging.commit()
    staging.release()
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging, old or lock left
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "metrics.json"]
    assert (out / "metrics.json").read_text() == "new"


def test_discard_leaves_nothing_not_even_the_folders_made_for_it(tmp_path):
    staging = Staging(tmp_path / "a" / "b" / "run")
    (staging.path / "series.npz").write_text("half")
    staging.discard()
    assert list(tmp_path.iterdir()) == []


def test_a_folder_of_other_files_or_a_file_is_refused(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    assert "holds files that are not a run" in out_folder_problem(tmp_path / "mine")
    (tmp_path / "f").write_text("x")
    assert "is not a folder" in out_folder_problem(tmp_path / "f")
    (tmp_path / "empty").mkdir()
    assert out_folder_problem(tmp_path / "empty") == "" and out_folder_problem(tmp_path / "new") == ""


def test_a_run_marker_name_alone_does_not_make_a_folder_replaceable(tmp_path):
    """Issue 20 item 1: a garbage metrics.json beside a thesis used to get the folder replaced whole."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "metrics.json").write_text("garbage")
    (mine / "thesis.tex").write_text("years of work")
    problem = out_folder_problem(mine)
    assert "holds files that are not a run" in problem and "metrics.json" in problem


@pytest.mark.parametrize("change", ["add", "edit", "other_writer"])
def test_a_run_folder_checked_file_by_file(tmp_path, change):
    out = _written_run(tmp_path / "run")
    if change == "add":
        (out / "notes.txt").write_text("mine")
        bad = "notes.txt"
    elif change == "edit":
        (out / "metrics.json").write_text("edited by hand, longer")
        bad = "metrics.json"
    else:
        doc = json.loads((out / MANIFEST).read_text())
        (out / MANIFEST).write_text(json.dumps({**doc, "writer": "sweep.py"}))
        bad = "metrics.json"
    assert foreign_files(out, "run.py")[0] == bad and "holds files that are not a run" in out_folder_problem(out)
    (out / "series.npz").unlink()  # a file of the run removed by its user is no reason to refuse
    if change == "add":
        (out / "notes.txt").unlink()
        assert out_folder_problem(out) == ""


def test_files_written_after_the_commit_are_adopted(tmp_path):
    out = _written_run(tmp_path / "run")
    before = snapshot(out)
    (out / "run.mp4").write_text("video")
    adopt(out, "run.py", before)
    assert out_folder_problem(out) == ""


def test_a_symbolic_link_is_refused_not_replaced(tmp_path):
    """Issue 20 item 4: the link used to be replaced by a real folder."""
    target = _written_run(tmp_path / "target")
    (tmp_path / "link").symlink_to(target)
    assert "is a symbolic link" in out_folder_problem(tmp_path / "link")


@pytest.mark.parametrize("out, needle", [("x" * 256, "longer than 255 bytes"), ("X/new/..", "'..' after a folder")])
def test_impossible_paths_are_named(tmp_path, out, needle):
    (tmp_path / "X").mkdir()
    (tmp_path / "X" / "thesis.tex").write_text("x")
    assert needle in out_folder_problem(tmp_path / out)


def test_a_second_writer_of_one_folder_is_refused(tmp_path):
    """Issue 20 item 6: the last of two runs silently replaced the first."""
    first = Staging(tmp_path / "run")
    with pytest.raises(FolderBusy, match=rf"another run.py \(pid {os.getpid()}\) is writing"):
        Staging(tmp_path / "run")
    first.discard()
    Staging(tmp_path / "run").discard()  # free again
    assert list(tmp_path.iterdir()) == []


def test_a_lock_held_by_another_process_and_released_when_it_dies(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from hydromj.sim.run_folder import FolderLock; "
        f"FolderLock({str(tmp_path / 'run')!r}); print('held', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderBusy, match=f"pid {holder.pid}"):
            FolderLock(tmp_path / "run")
    finally:
        holder.kill()
        holder.wait()
    FolderLock(tmp_path / "run").release()  # the kernel released it with its dead holder


def test_stale_staging_folders_of_a_dead_run_are_removed_and_only_those(tmp_path):
    """Issue 20 item 5: a killed run's .NAME.partial-XXXX stayed for good."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    host = socket.gethostname()

    def staged(name, marker):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "series.npz").write_text("half")
        if marker is not None:
            (folder / STAGING_MARKER).write_text(json.dumps(marker))
        return folder

    stale = staged(".run.partial-aaaa", {"pid": dead_pid, "host": host})
    alive = staged(".run.partial-bbbb", {"pid": os.getppid(), "host": host})
    elsewhere = staged(".run.partial-cccc", {"pid": dead_pid, "host": host + "-other"})
    unmarked = staged(".run.partial-dddd", None)
    assert stale_staging(tmp_path) == [stale]
    Staging(tmp_path / "run").discard()
    assert not stale.exists() and alive.exists() and elsewhere.exists() and unmarked.exists()


def test_the_run_folder_follows_the_umask(tmp_path):
    """Issue 20 item 10: mkdtemp's 0700 was kept whatever the umask."""
    old = os.umask(0o022)
    try:
        out = _written_run(tmp_path / "run")
    finally:
        os.umask(old)
    assert (out.stat().st_mode & 0o777) == 0o755


def test_a_stop_signal_between_the_commits_two_moves_waits_for_both(tmp_path, monkeypatch):
    """SIGTERM while the earlier run is moved aside, in a process with a second thread (where the kernel may hand
    the signal to that thread, so the main thread's signal mask does not hold it): the new run still lands whole
    and the stop comes after the commit."""
    import signal
    import threading

    from hydromj.sim import run_folder

    out = _written_run(tmp_path / "run", ("metrics.json",))
    staging = Staging(out)
    (staging.path / "metrics.json").write_text("new")
    real, calls = os.replace, []

    def replace_then_terminate(src, dst):
        real(src, dst)
        if os.fspath(src) in (os.fspath(out), os.fspath(staging.path)):  # the commit's two moves
            calls.append(dst)
            if len(calls) == 1:  # the earlier run is aside, the new one not yet in place
                os.kill(os.getpid(), signal.SIGTERM)

    stopped = threading.Event()
    idle = threading.Thread(target=stopped.wait, daemon=True)   # a thread that does not block the signal
    idle.start()

    def on_term(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    monkeypatch.setattr(run_folder.os, "replace", replace_then_terminate)
    try:
        with pytest.raises(KeyboardInterrupt):  # raised by the commit itself, once it is done
            staging.commit()
    finally:
        signal.signal(signal.SIGTERM, old)
        stopped.set()
        staging.release()
    assert len(calls) == 2
    assert (out / "metrics.json").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
