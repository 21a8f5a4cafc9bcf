"""The layering of docs/architecture.md: what each package may import, and no global side effects on import."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT_PACKAGES = {"hcm", "generator", "evaluation", "baselines", "hcm_demo"}
#: package -> the project packages its modules may import (third-party packages are always allowed).
ALLOWED = {"hcm": {"hcm"}, "generator": {"hcm", "generator"}, "evaluation": {"hcm", "evaluation"}}


def _project_imports(path: Path) -> list[tuple[int, str]]:
    """``(line, top-level package)`` of every absolute import of a project package in ``path``,
    wherever it is (module level, inside functions, under ``if TYPE_CHECKING``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found += [(node.lineno, n.split(".")[0]) for n in names if n.split(".")[0] in PROJECT_PACKAGES]
    return found


def test_the_ast_scan_sees_every_kind_of_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import numpy\nimport generator.spec\nfrom baselines.runner import run_method\n"
                 "from . import sibling\ndef f():\n    from generator import dataset\n    import hcm.io as io\n")
    assert _project_imports(f) == [(2, "generator"), (3, "baselines"), (6, "generator"), (7, "hcm")]


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_what_it_may(package):
    """evaluation/ imports only hcm (and third-party packages), so scoring needs neither the generator
    (Blender) nor the baselines (torch optimisers); the generator needs no evaluator or method; hcm/
    imports nothing of the project above it (docs/architecture.md)."""
    modules = sorted((ROOT / package).rglob("*.py"))
    assert modules, package
    bad = [f"{m.relative_to(ROOT)}:{line}: imports {name}" for m in modules
           for line, name in _project_imports(m) if name not in ALLOWED[package]]
    assert not bad, "\n".join(bad)


def test_plotting_modules_leave_the_matplotlib_backend_alone():
    """Importing the plotting modules (the evaluator's, hcm.body.figures) switches no global backend:
    figures are drawn on an Agg canvas of their own (``evaluation.plots.new_figure``)."""
    code = ("import sys, matplotlib\n"
            "import evaluation.plots, evaluation.leaderboard, hcm.body.figures\n"
            "before = matplotlib.get_backend()\n"
            "fig = evaluation.plots.new_figure(figsize=(2, 2)); fig.subplots().plot([0, 1], [1, 0])\n"
            "import io; buf = io.BytesIO(); fig.savefig(buf, format='png')\n"
            "assert buf.getvalue()[:8] == b'\\x89PNG\\r\\n\\x1a\\n'\n"
            "print(before, matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)\n")
    env = {**os.environ, "MPLBACKEND": "svg"}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["svg", "svg", "False"]
