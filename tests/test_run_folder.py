"""hydromj.sim.run_folder: a run folder is written whole or not at all, and never over a user's files."""

from hydromj.sim.run_folder import Staging, out_folder_problem


def test_commit_replaces_an_earlier_run_whole(tmp_path):
    out = tmp_path / "run"
    (out / "pid").mkdir(parents=True)
    (out / "summary.json").write_text("{}")
    (out / "pid" / "metrics.json").write_text("{}")
    assert out_folder_problem(out) == ""
    staging = Staging(out)
    assert staging.path.parent == tmp_path and staging.path.name.startswith(".run.partial-")
    (staging.path / "metrics.json").write_text("new")
    staging.commit()
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert [p.name for p in out.iterdir()] == ["metrics.json"] and (out / "metrics.json").read_text() == "new"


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
