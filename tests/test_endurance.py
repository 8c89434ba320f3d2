"""Endurance: a 600 s run of each controller stays bounded (issue 6), and the checks can fail."""

import numpy as np
import pytest

from hydromj.cli import endurance as endurance_cli
from hydromj.studies import endurance
from hydromj.controllers import PAPER_CONTROLLERS


@pytest.mark.long  # minutes of CPU: .ci/run runs it after the suite (pytest -m long)
@pytest.mark.parametrize("name", PAPER_CONTROLLERS)
def test_600s_run_stays_bounded(name):
    result = endurance.run(name, duration=600.0)
    assert result.status == "ok", result.message
    stats = endurance.period_statistics(result, endurance.reference_period())
    assert len(stats["rms_error_deg"]) == int(600.0 // endurance.reference_period())  # 59 whole periods
    assert endurance.boundedness_problems(stats) == []
    if name == "absmc":
        assert "w1_norm_max_abs" in stats and "eta2_max_abs" in stats


@pytest.mark.long
@pytest.mark.parametrize("name", ["bsmc", "absmc"])
def test_600s_without_leakage_stays_bounded(name):
    """Without the leakage that damps the oil columns the sampled-data loops stay bounded over 600 s,
    and the torque-loop network's weights with them (they drifted without bound in the paper's form)."""
    from hydromj import PlantConfig

    result = endurance.run(name, duration=600.0, config=PlantConfig().replace(**{"leakage.enabled": False}))
    assert result.status == "ok", result.message
    stats = endurance.period_statistics(result, endurance.reference_period())
    assert endurance.boundedness_problems(stats) == []
    if name == "absmc":
        assert weight_drift(result.time, result.signals["w2_norm"]) <= 0.5


def weight_drift(time, weight_norms, window=10.0):
    """The weights' trend over the run's second half, as the growth it would add over another 600 s, over
    their level (the largest joint's): about 0.1 for a norm that wanders about a level (joint 3's network, 3-4.5
    mV over 1800 s, measured), 1.33 for a norm growing in proportion to time, 0.67 for one growing as its root."""
    half = time >= 0.5 * time[-1]
    t, w = time[half], np.abs(weight_norms[half])
    starts = np.arange(t[0], t[-1] - window + 1e-9, window)
    peaks = np.array([w[(t >= a) & (t < a + window)].max(axis=0) for a in starts])  # (windows, joints)
    slopes = np.polyfit(starts, peaks, 1)[0]
    return float(np.max(np.maximum(slopes, 0.0) * 600.0 / np.maximum(peaks.mean(axis=0), 1e-12)))



def test_weight_drift_tells_growth_from_wander():
    """The weights' check fails on a norm that grows in proportion to time or to its root, not on one that
    wanders about a level."""
    t = np.arange(60000) * 0.01
    wander = 0.003 + 5e-4 * np.sin(2 * np.pi * t / 97.0)[:, None] * np.ones(3)
    assert weight_drift(t, wander) <= 0.5
    assert weight_drift(t, 1e-5 * t[:, None] * np.ones(3)) > 0.5
    assert weight_drift(t, 1e-4 * np.sqrt(t)[:, None] * np.ones(3)) > 0.5

def synthetic_stats(n=40):
    rng = np.random.default_rng(0)
    return {
        "rms_error_deg": 0.1 + 0.001 * rng.random((n, 3)),
        "head_pressure_mean_bar": 50 + 0.1 * rng.random((n, 3)),
        "rod_pressure_mean_bar": 40 + 0.1 * rng.random((n, 3)),
        "pressure_max_bar": 80 + 0.1 * rng.random((n, 3)),
        "linkage_gap_max_um": 0.5 + 0.01 * rng.random(n),
        "w1_norm_max_abs": 2.0 + 0.01 * rng.random((n, 3)),
    }


def test_bounded_synthetic_passes():
    assert endurance.boundedness_problems(synthetic_stats()) == []


@pytest.mark.parametrize("key, change, needle", [
    ("w1_norm_max_abs", lambda v: v * np.linspace(1, 3, len(v))[:, None], "w1_norm_max_abs of joint"),
    ("rms_error_deg", lambda v: v * np.linspace(1, 4, len(v))[:, None], "rms_error_deg of joint"),
    ("head_pressure_mean_bar", lambda v: v + np.linspace(0, 20, len(v))[:, None], "drifted"),
    ("linkage_gap_max_um", lambda v: v + np.linspace(0, 30, len(v)), "linkage gap"),
])
def test_growth_and_drift_are_caught(key, change, needle):
    stats = synthetic_stats()
    stats[key] = change(stats[key])
    problems = endurance.boundedness_problems(stats)
    assert problems and any(needle in p for p in problems)


@pytest.mark.parametrize("args, needle", [(["--ctrl", "foo"], "unknown controller"),
                                          (["--duration", "-1"], "positive"),
                                          (["--duration", "10"], "at least 4 periods"),
                                          (["--payload", "-3"], "non-negative"),
                                          # issue 20 item 8: taken (5000 s), or [controller.*] ignored
                                          (["--duration", "5000"], "at most 3600 s"),
                                          (["--config", "kp_true.toml"], "gain 'kp' must be a number"),
                                          (["--ctrl", "pid", "--config", "bad_umax.toml"], "'u_max' must be positive"),
                                          (["--config", "unknown.toml"], "[controller.pidd]: unknown controller")])
def test_bad_input_is_one_line_exit_2(capsys, args, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kp_true.toml").write_text("[controller.pid]\nkp = true\n")
    (tmp_path / "bad_umax.toml").write_text("[controller.bsmc]\nu_max = -1.0\n")
    (tmp_path / "unknown.toml").write_text("[controller.pidd]\nkp = 1.0\n")
    assert endurance_cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
