"""A scenario file in a study: read relative to the study, run on the case's worker, hashed into the case id."""

from __future__ import annotations

from pathlib import Path

from hydromj import studies as S

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "scenarios"


def test_a_study_runs_a_scenario_file_and_its_content_is_in_the_case_id(tmp_path):
    sc = tmp_path / "hold.toml"
    sc.write_text('units = "deg"\nduration = 0.3\n[reference]\ntype = "step"\ninitial = [0, 20, 40]\n'
                  'final = [2, 22, 42]\ntime = 0.1\n[[event]]\ntype = "tool_force"\nstart = 0.2\nforce = [0, 0, -30]\n')
    study_file = tmp_path / "study.toml"
    study_file.write_text('name = "s"\ncontrollers = ["pid"]\nscenario = "hold.toml"\n')
    study = S.load_study(study_file)
    assert study.scenario == str(sc.resolve()) and study.duration == 0.3
    cases = S.plan(study)
    row = S.run_case(cases[0])
    assert row["status"] == "ok", row["message"]
    sc.write_text(sc.read_text().replace("-30", "-60"))
    assert S.plan(S.load_study(study_file))[0].case_id != cases[0].case_id


def test_the_example_study_reads():
    study = S.load_study(EXAMPLES / "pick_and_place_study.toml")
    assert len(S.plan(study)) == 9 and study.duration == 11.0


def test_the_recording_a_scenario_file_names_is_part_of_the_case_id(tmp_path):
    """Editing the CSV a TOML scenario reads changes the case ids, so a resumed study reruns them."""
    import shutil

    from hydromj import studies as S

    root = Path(__file__).resolve().parent.parent
    shutil.copyfile(root / "examples" / "scenarios" / "recorded.csv", tmp_path / "rec.csv")
    (tmp_path / "task.toml").write_text('duration = 1.5\n[reference]\ntype = "csv"\nfile = "rec.csv"\n')

    def ids():
        study = S.study_from_dict({"controllers": ["pid"], "scenario": "task.toml", "duration": 1.2},
                                  base_dir=tmp_path)
        return [c.case_id for c in S.plan(study)]

    before = ids()
    lines = (tmp_path / "rec.csv").read_text().splitlines()
    lines[-1] = lines[-1].rsplit(",", 1)[0] + ",0.5"  # one recorded angle changed
    (tmp_path / "rec.csv").write_text("\n".join(lines) + "\n")
    assert ids() != before
