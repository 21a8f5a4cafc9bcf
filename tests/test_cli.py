"""``hcm.cli``: every console script says a bad flag in one line (``PROG: error: …``) and exits 2."""

from __future__ import annotations

import importlib

import pytest

from hcm.cli import ArgumentParser

#: console script → (its entry point, arguments with one bad flag value, what the line must name).
SCRIPTS = {
    "hcm-eval": ("evaluation.cli:main", ["pred", "--bootstrap", "many"], "--bootstrap"),
    "hcm-leaderboard": ("evaluation.leaderboard_cli:main", ["--out", "board.md"], "results"),
    "hcm-check": ("generator.check_cli:main", ["ds", "--stride", "x"], "--stride"),
    "hcm-generate": ("generator.cli:main", ["--out", "ds", "--camera", "drone"], "--camera"),
    "hcm-perceive": ("baselines.perceive_cli:main", ["ds", "--out", "obs", "--noise", "loud"], "--noise"),
    "hcm-baseline": ("baselines.baseline_cli:main", ["magic", "--obs", "obs", "--out", "pred"], "magic"),
    "hcm-baseline direct": ("baselines.baseline_cli:main", ["direct", "--obs", "o", "--out", "p", "--device", "tpu"],
                            "--device"),
    "hcm-motion": ("hcm.motion.cli:main", [], "command"),
    "hcm-motion sample": ("hcm.motion.cli:main", ["sample", "walk_straight", "--seed", "x", "--out", "m.npz"], "--seed"),
    "hcm-train-prior": ("baselines.prior.cli:main", ["--clips", "x"], "--clips"),
}


@pytest.mark.parametrize("prog", sorted(SCRIPTS))
def test_a_bad_flag_is_one_line_and_exit_2(prog, capsys):
    """Reliability table: argparse printed its usage (one to four lines) before the error."""
    entry, argv, names = SCRIPTS[prog]
    module, _, attr = entry.partition(":")
    main = getattr(importlib.import_module(module), attr)
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"{prog}: error: ") and names in err[0] and err[0].endswith(f"(see {prog} --help)")


def test_a_long_message_is_folded_into_one_line(capsys):
    p = ArgumentParser(prog="tool")
    with pytest.raises(SystemExit):
        p.error("first part\n  and the rest")
    assert capsys.readouterr().err == "tool: error: first part and the rest (see tool --help)\n"
