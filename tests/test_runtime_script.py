"""``benchmarks/runtime.py`` (docs/baselines.md, "Runtime"): the scaled schedules, the resumable results
file, the skips, the exponent, the table, the plot, and one short run of the script."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from benchmark_scripts import BENCHMARKS, load_benchmark
from hcm.errors import HCMInputError

SCRIPT = BENCHMARKS / "runtime.py"
SETTINGS = {"schedule": 0.1, "threads": 2, "device": "cpu", "torch": "2.13.0"}


@pytest.fixture(scope="module")
def rt():
    return load_benchmark("runtime")


def test_a_scaled_schedule_keeps_what_sets_the_growth(rt):
    from baselines.glamr.method import GlamrOptions
    from baselines.slahmr.method import SlahmrOptions

    s = rt.scaled_options("slahmr", 0.1)
    d = SlahmrOptions()
    assert (s.root_iters, s.smooth_iters, s.init_steps, s.chunk_steps) == (3, 6, 2, 2)
    assert (s.chunk_size, s.lbfgs_max_iter, s.lr) == (d.chunk_size, d.lbfgs_max_iter, d.lr)
    assert rt.scaled_options("slahmr", 1.0) == d  # F = 1 is the default schedule
    pace = rt.scaled_options("pace", 0.1)
    assert [st.steps for st in pace.config.stages] == [50, 50, 50, 50] and not pace.variants
    assert rt.scaled_options("glamr", 0.0).steps == 1 and rt.scaled_options("glamr", 1.0) == GlamrOptions()
    assert rt.scaled_options("direct", 0.1) is None


def test_the_exponent_of_a_power_law(rt):
    frames = [250, 500, 1000, 2000]
    assert rt.fitted_exponent(frames, [3.0 * f ** 1.7 for f in frames]) == pytest.approx(1.7)
    assert math.isnan(rt.fitted_exponent([250], [3.0]))


def test_the_results_file_resumes_and_refuses_other_settings(rt, tmp_path):
    path = tmp_path / "rt.json"
    r = rt.Results(path, SETTINGS, {"pace": "a", "slahmr": "b"})
    r.add("pace", 4, 250, 10.0)
    r.add("slahmr", 4, 250, 50.0)
    again = rt.Results(path, SETTINGS, {"pace": "a", "slahmr": "b"})
    assert again.points == {("pace", 4, 250): 10.0, ("slahmr", 4, 250): 50.0}
    with pytest.raises(HCMInputError, match=r"rt.json: key 'settings.schedule' is 0.1, this run's is 0.5"):
        rt.Results(path, {**SETTINGS, "schedule": 0.5}, {"pace": "a"})
    changed = rt.Results(path, SETTINGS, {"pace": "a", "slahmr": "new"})  # SLAHMR-style's code changed
    assert changed.points == {("pace", 4, 250): 10.0}
    only_pace = rt.Results(path, SETTINGS, {"pace": "a"})  # a method not run now keeps its points
    assert ("slahmr", 4, 250) in only_pace.points and only_pace.code["slahmr"] == "b"
    path.write_text(json.dumps({"format": "other"}))
    with pytest.raises(HCMInputError, match="key 'format'"):
        rt.Results(path, SETTINGS, {})


def test_longer_lengths_are_skipped_after_a_point_over_max_seconds(rt):
    frames = [250, 500, 1000]
    r = rt.Results(None, SETTINGS, {})
    r.add("slahmr", 4, 250, 100.0)
    r.add("slahmr", 4, 500, 700.0)
    r.add("pace", 4, 250, 5.0)
    assert rt.skip_reason(r, "slahmr", 4, 1000, frames, 600) == "500 frames took 700 s > --max-seconds 600"
    assert rt.skip_reason(r, "slahmr", 4, 500, frames, 600) is None
    assert rt.skip_reason(r, "slahmr", 4, 1000, frames, None) is None
    assert rt.skip_reason(r, "slahmr", 1, 1000, frames, 600) is None  # another number of people
    lines = rt.table_lines(r, ("slahmr", "pace"), frames, [4], 600)
    assert lines[2] == ("| SLAHMR-style | 4 | 100.0 | 700.0 | skipped (500 frames took 700 s > --max-seconds 600) "
                        f"| {math.log(7) / math.log(2):.2f} (250, 500) |")
    assert lines[3] == "| PACE | 4 | 5.00 | — | — | — |"


def test_the_checks_compare_the_exponents_and_the_1000_frame_ratio(rt):
    frames = [250, 500, 1000]
    r = rt.Results(None, SETTINGS, {})
    for f in frames:
        r.add("pace", 4, f, 0.01 * f)            # exponent 1
        r.add("slahmr", 4, f, 1e-4 * f ** 2)     # exponent 2, 100 s at 1000 frames: 10× PACE's
    out = rt.checks(r, frames, [4])
    assert out == ["4 people: PACE's exponent 1.00 ≤ 1.0: yes",
                   "4 people: SLAHMR-style's exponent 2.00 above PACE's 1.00: yes",
                   "1000 frames × 4 people: SLAHMR-style 10.0× PACE's time (target ≥ 5×): yes"]
    r.add("slahmr", 4, 1000, 30.0)
    assert rt.checks(r, frames, [4])[-1].endswith("3.0× PACE's time (target ≥ 5×): NO")


def test_a_run_that_stopped_a_phase_early_is_kept_but_not_fitted_nor_checked(rt, tmp_path):
    """A stopped run did not run its schedule: its time is shown, marked, and left out of the fit and the checks."""

    class Output:  # the part of a MethodOutput the runtime reads
        log = {"stages": [{"name": "root_fit", "stopped": None},
                          {"name": "motion_chunks", "stopped": "non-finite energy at step 4"}]}

    assert rt.stopped_phases(Output()) == "motion_chunks: non-finite energy at step 4"
    assert rt.stopped_phases(object()) is None
    frames = [250, 500, 1000]
    path = tmp_path / "rt.json"
    r = rt.Results(path, SETTINGS, {"pace": "a", "slahmr": "b"})
    for f in frames:
        r.add("pace", 4, f, 0.01 * f)
    r.add("slahmr", 4, 250, 10.0)
    r.add("slahmr", 4, 500, 40.0)
    r.add("slahmr", 4, 1000, 60.0, rt.stopped_phases(Output()))
    again = rt.Results(path, SETTINGS, {"pace": "a", "slahmr": "b"})
    assert again.stopped == {("slahmr", 4, 1000): "motion_chunks: non-finite energy at step 4"}
    assert again.curve("slahmr", 4, frames) == ([250, 500], [10.0, 40.0])
    assert again.curve("slahmr", 4, frames, stopped=True) == ([1000], [60.0])
    assert rt.table_lines(again, ("slahmr",), frames, [4], None)[2] == \
        "| SLAHMR-style | 4 | 10.0 | 40.0 | 60.0 (stopped) | 2.00 (250, 500) |"
    out = rt.checks(again, frames, [4])
    assert "4 people: SLAHMR-style's exponent 2.00 above PACE's 1.00: yes" in out
    assert out[-1] == "1000 frames × 4 people: SLAHMR-style against PACE not measured (a point missing or stopped)"


def test_the_plot_is_a_log_log_picture(rt, tmp_path):
    out = tmp_path / "runtime.png"
    rt.plot_runtime({("pace", 4): ([250, 500, 1000], [10.0, 14.0, 20.0]),
                     ("slahmr", 1): ([250, 500], [30.0, 110.0]), ("glamr", 4): ([], [])}, out, title="two threads",
                    stopped={("slahmr", 1): ([1000], [90.0]), ("pace", 4): ([], [])})
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 200 and img.shape[1] > 300 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20


def test_a_short_run_writes_its_points_and_resumes(tmp_path):
    results, plot = tmp_path / "rt.json", tmp_path / "rt.png"
    cmd = [sys.executable, str(SCRIPT), "--methods", "direct", "--frames", "20", "40", "--people", "1",
           "--schedule", "0.5", "--threads", "1", "--results", str(results), "--plot", str(plot)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "each method's schedule × 0.5 (fewer steps than the defaults)" in r.stdout
    assert "| direct | 1 | " in r.stdout and "direct, 1 person, 40 frames:" in r.stdout and plot.exists()
    first = json.loads(results.read_text())
    assert [(p["method"], p["people"], p["frames"]) for p in first["points"]] == [("direct", 1, 20), ("direct", 1, 40)]
    assert first["settings"]["schedule"] == 0.5 and first["settings"]["threads"] == 1 and first["code"]["direct"]
    again = subprocess.run(cmd, capture_output=True, text=True)  # nothing left to measure
    assert again.returncode == 0 and "frames:" not in again.stdout
    assert json.loads(results.read_text()) == first
    other = subprocess.run(cmd[:-4] + ["--schedule", "0.25", "--results", str(results)], capture_output=True, text=True)
    assert other.returncode == 2 and "key 'settings.schedule' is 0.5, this run's is 0.25" in other.stderr
    assert "Traceback" not in other.stderr
    table = subprocess.run([sys.executable, str(SCRIPT), "--table-only", "--results", str(results), "--methods",
                            "direct,pace", "--frames", "20", "40", "--people", "1"], capture_output=True, text=True)
    assert table.returncode == 0 and "frames:" not in table.stdout, table.stderr
    assert "schedule × 0.5" in table.stdout and "| PACE | 1 | — | — | — |" in table.stdout
    missing = subprocess.run([sys.executable, str(SCRIPT), "--table-only", "--results", str(tmp_path / "none.json")],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and "none.json: not a readable results file" in missing.stderr


@pytest.mark.parametrize("args, message", [(["--methods", "nope"], "--methods: unknown method 'nope'"),
                                           (["--schedule", "1.5"], "--schedule: expected a fraction in (0, 1]"),
                                           (["--frames", "0"], "--frames: expected numbers >= 1")])
def test_bad_flags_are_refused(args, message):
    r = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)
    assert r.returncode == 2 and message in r.stderr, r.stderr


def test_paces_own_runtime_table_runs_on_the_shared_fixtures(tmp_path):
    r = subprocess.run([sys.executable, str(BENCHMARKS / "pace.py"), "--runtime", "--frames", "20", "40",
                        "--people", "1", "--steps", "1"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "| 20 | " in r.stdout and "| 40 | " in r.stdout and "fitted exponent" in r.stdout
