"""``benchmarks/reliability.py`` (docs/reliability.md): a few of its cases through its own runner, so the
script that prints the table cannot rot; and its verdicts on made-up outcomes."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "reliability.py"


@pytest.fixture(scope="module")
def reliability():
    spec = importlib.util.spec_from_file_location("reliability", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["reliability"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("reliability", None)


#: (command, case description): cases that need none of the inputs the script makes (no dataset to render).
QUICK = [("hcm-check", "no such dataset"), ("hcm-baseline", "no method"), ("hcm-generate", "--n 0"),
         ("hcm-motion", "sample: --seed -1"), ("hcm-train-prior", "--out an existing folder")]


def test_a_few_cases_run_as_the_table_expects(reliability, tmp_path):
    cases = {(c.command, c.what): c for c in reliability.all_cases()}
    chosen = [cases[key] for key in QUICK]
    assert all(not c.needs for c in chosen)
    outcomes = reliability.run_cases(chosen, tmp_path, jobs=2, progress=False)
    assert [o.case for o in outcomes] == chosen
    assert all(o.ok for o in outcomes), [(o.case.command_line, o.problems, o.message) for o in outcomes]
    table = reliability.markdown_table(outcomes)
    assert table.count("| ok |") == len(chosen) and "## hcm-train-prior" in table
    assert reliability.summary_line(outcomes, 12.0, 2) == "5 cases, 5 as expected, 0 failed (12 s with --jobs 2)"


def test_the_table_covers_every_command_with_unique_rows(reliability):
    cases = reliability.all_cases()
    assert len(cases) >= 150
    assert {c.command for c in cases} == {"hcm-eval", "hcm-leaderboard", "hcm-check", "hcm-perceive", "hcm-baseline",
                                          "hcm-generate", "hcm-motion", "hcm-train-prior"}
    keys = [(c.command, c.what) for c in cases]
    assert len(set(keys)) == len(keys), "two cases with the same description"
    assert all(set(c.needs) <= set(reliability.INPUTS) for c in cases)


@pytest.mark.parametrize("status, stderr, problems", [
    (2, "hcm-x: error: a.json: expected valid JSON\n", []),
    (1, "Traceback (most recent call last):\n  File ...\nValueError: a.json\n",
     ["exit 1, expected 2", "traceback", "3 lines on stderr", "does not name 'a.json'"]),
    (2, "usage: hcm-x [-h]\nhcm-x: error: a.json: bad\n", ["2 lines on stderr", "does not name 'a.json'"]),
    (2, "hcm-x: error: something is wrong\n", ["does not name 'a.json'"]),
    (0, "", ["exit 0, expected 2", "0 lines on stderr", "does not name 'a.json'"]),
    (None, "", ["ran past 300 s", "0 lines on stderr", "does not name 'a.json'"]),
])
def test_what_makes_a_row_fail(reliability, status, stderr, problems):
    case = reliability.Case("hcm-x", "broken JSON", "a.json", "a.json")
    _, found = reliability.judge(case, status, "", stderr, [])
    assert found == problems
    _, found = reliability.judge(case, 2, "", "hcm-x: error: a.json: bad\n", ["results.json"])
    assert found == ["results.json changed"]


def test_a_failed_check_is_judged_by_its_report(reliability):
    case = reliability.Case("hcm-check", "a mask cut", "ds", "mask", status=1)
    report = "sequence  frames\nFAIL seq_00000: format: 1 of 8 checked masks files cannot be decoded\nFAILED\n"
    message, found = reliability.judge(case, 1, report, "", [])
    assert message.startswith("FAIL seq_00000: format:") and found == []
    _, found = reliability.judge(case, 1, report, "Warp CUDA warning: no driver\n", [])
    assert found == ["stderr not empty"]
