"""Bad input to every command, run for real: the table of docs/reliability.md (issue 16).

    .venv/bin/python benchmarks/reliability.py [--jobs 2] [--only TEXT] [--keep DIR] [--write docs/reliability.md]

First it makes small valid inputs in a temporary folder with the commands themselves (a one-sequence
dataset of 160×90 × 8 frames at preview quality, its observations, the direct baseline's predictions and
their results.json; motion files: a procedural ``motion.npz``, a BVH, an AMASS-like ``.npz`` and, where
``shared/data/cmu/02`` is there, a CMU clip), only those the chosen cases need. Then it runs every case:
one command line, in a folder of its own holding copies of the inputs it breaks (the case's ``prepare``).

The project's rule for bad input: one line on stderr that names the file, the key or the flag and what
was expected; exit status 2; never a traceback; nothing already written lost. A row fails when

* the exit status is not the expected one (2 for bad input; 1 where docs/check.md says a damaged frame
  file is a failed ``hcm-check`` check, with the report on stdout and nothing on stderr);
* a traceback is printed (stdout or stderr);
* the message is not one line: stderr less the documented notices of :data:`NOTICES`;
* the message does not name what the case broke (``Case.names``: the file, the key or the flag);
* a file the case put in place beforehand (``Case.keep``: an ``--out`` file, an earlier dataset or
  results) was changed or removed;
* the command ran past its time (``Case.timeout``).

Prints the table as Markdown, one section per command, then ``N cases, N as expected, N failed``; exits 0
when every row is as expected, 1 otherwise. ``--write PATH`` writes the table under a header saying how it
was made (atomically). Each case starts a Python process that imports numpy and often torch (1-4 s);
``--jobs 2`` runs two at once.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_CMU = ROOT.parent / "shared" / "data" / "cmu" / "02"
SEQ = "seq_00000"
#: The tiny run of every ``hcm-generate`` case; the case's own flags come after (argparse keeps the last).
TINY = "--n 1 --frames 8 --resolution 160x90 --quality preview --people 1-2 --no-usd --quiet"
#: stderr lines a command prints on purpose before it refuses its input (not part of the message).
NOTICES = ("hcm-eval: scoring against ", "hcm-generate: 1 sequences to make", "hcm-generate: 0 sequences to make")
#: Where a case's message names a record's absolute path to the shared inputs.
BASE_LABEL = "BASE"
#: The user a case with ``unreadable=True`` runs as when this script runs as root (root reads every file).
NOBODY = 65534

Breaker = Callable[[Path], None]


@dataclass(frozen=True)
class Case:
    """One bad input: ``command args`` run in a folder holding copies of ``needs`` broken by ``prepare``.

    ``names`` is what the message must contain (the file, key or flag at fault; a tuple: each of them);
    ``keep`` are paths, relative to the case folder, that must be byte for byte the same after the run;
    ``env`` is added to the environment; ``unreadable`` runs the command as a user who cannot read what
    ``prepare`` took the read permission from."""

    command: str
    what: str
    args: str
    names: str | tuple[str, ...]
    needs: tuple[str, ...] = ()
    prepare: tuple[Breaker, ...] = ()
    status: int = 2
    keep: tuple[str, ...] = ()
    env: tuple[tuple[str, str], ...] = ()
    unreadable: bool = False
    timeout: float = 300.0

    @property
    def command_line(self) -> str:
        return f"{self.command} {self.args}".strip()

    @property
    def shown(self) -> str:
        """The command line as the table shows it: ``$TINY`` for the flags of :data:`TINY`."""
        return self.command_line.replace(TINY, "$TINY")


@dataclass
class Outcome:
    """What a case did: its exit status (``None``: killed at its time limit), the message shown in the
    table, and why the row fails (empty: as expected)."""

    index: int
    case: Case
    status: int | None
    message: str
    problems: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.problems


# -- breaking inputs ------------------------------------------------------------------------------------

DELETE = object()  #: json_set / npz_set: remove the key


def write_bytes(rel: str, data: bytes) -> Breaker:
    def apply(folder: Path) -> None:
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    return apply


def write_text(rel: str, text: str) -> Breaker:
    return write_bytes(rel, text.encode())


def truncate(rel: str, share: float = 0.5) -> Breaker:
    """Keep the first ``share`` of the file's bytes (a write cut short)."""
    def apply(folder: Path) -> None:
        data = (folder / rel).read_bytes()
        (folder / rel).write_bytes(data[: int(len(data) * share)])
    return apply


def remove(rel: str) -> Breaker:
    def apply(folder: Path) -> None:
        path = folder / rel
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    return apply


def make_dir(rel: str) -> Breaker:
    return lambda folder: (folder / rel).mkdir(parents=True, exist_ok=True)


def copy(src: str, dst: str) -> Breaker:
    def apply(folder: Path) -> None:
        (shutil.copytree if (folder / src).is_dir() else shutil.copyfile)(folder / src, folder / dst)
    return apply


def unreadable(rel: str) -> Breaker:
    """Take every permission from the file (read as another user than root: :attr:`Case.unreadable`)."""
    return lambda folder: os.chmod(folder / rel, 0)


def json_edit(rel: str, edit: Callable[[Any], Any]) -> Breaker:
    """Replace the JSON in ``rel`` by ``edit(obj)`` (NaN and infinities written as JSON's extensions)."""
    def apply(folder: Path) -> None:
        path = folder / rel
        path.write_text(json.dumps(edit(json.loads(path.read_text())), indent=1))
    return apply


def _set_dotted(obj: Any, dotted: str, value: Any) -> Any:
    *parents, last = dotted.split(".")
    node = obj
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node[part]
    key: Any = int(last) if isinstance(node, list) else last
    if value is DELETE:
        del node[key]
    else:
        node[key] = value
    return obj


def json_set(rel: str, dotted: str, value: Any) -> Breaker:
    """Set (or with :data:`DELETE` remove) the value at a dotted key (``people.0.motion_source``)."""
    return json_edit(rel, lambda obj: _set_dotted(obj, dotted, value))


def npz_edit(rel: str, edit: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]) -> Breaker:
    """Replace the arrays of ``rel`` by ``edit(arrays)``; object arrays are written pickled on purpose."""
    def apply(folder: Path) -> None:
        path = folder / rel
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        with open(path, "wb") as f:
            np.savez(f, **edit(arrays))
    return apply


def npz_set(rel: str, key: str, value: Any) -> Breaker:
    """Set (or with :data:`DELETE` remove) one array; a callable value is applied to the array there."""
    def edit(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if value is DELETE:
            del arrays[key]
        else:
            arrays[key] = value(arrays[key]) if callable(value) else np.asarray(value)
        return arrays
    return npz_edit(rel, edit)


def with_nan(a: np.ndarray) -> np.ndarray:
    a = a.astype(np.float64).copy()
    a.flat[0] = np.nan
    return a


GARBAGE = bytes(range(256)) * 3  #: bytes that are no format at all


# -- the valid inputs ------------------------------------------------------------------------------------

def console_script(name: str) -> str:
    """The project's console script ``name`` beside this interpreter (the venv's), else on PATH."""
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else (shutil.which(name) or name)


def _run_tool(argv: Sequence[str], cwd: Path) -> None:
    r = subprocess.run([console_script(argv[0]), *argv[1:]], cwd=cwd, capture_output=True, text=True,
                       stdin=subprocess.DEVNULL, env=case_environment(cwd, ()))
    if r.returncode != 0:
        raise SystemExit(f"reliability: making the inputs failed: {' '.join(argv)} exited {r.returncode}\n"
                         f"{r.stderr[-3000:]}")


def _make_dataset(base: Path) -> None:
    _run_tool(["hcm-generate", "--out", "ds", *shlex.split(TINY.replace("--no-usd ", "")), "--seed", "0",
               "--people", "2-2"], base)


def _perceive(base: Path) -> None:
    _run_tool(["hcm-perceive", "ds", "--out", "obs"], base)


def _predict(base: Path) -> None:
    _run_tool(["hcm-baseline", "direct", "--obs", "obs", "--out", "pred"], base)


def _score(base: Path) -> None:
    _run_tool(["hcm-eval", "pred", "--out", "results.json", "--bootstrap", "20", "--workers", "1"], base)


def _sample_motion(base: Path) -> None:
    _run_tool(["hcm-motion", "sample", "walk_straight", "--seed", "0", "--out", "motion.npz"], base)


def _write_bvh(base: Path) -> None:
    from hcm.motion.bvh import write_bvh
    from hcm.motion.core import load_motion
    from hcm.motion.retarget import default_body_rest

    rest, _ = default_body_rest()
    write_bvh(base / "clip.bvh", load_motion(base / "motion.npz"), rest)


def _write_amass(base: Path) -> None:
    """An AMASS-like SMPL-H clip: 40 frames at 60 fps of a body standing still."""
    poses = np.zeros((40, 156))
    poses[:, 0] = np.pi / 2  # AMASS roots carry SMPL's y-up to z-up turn
    trans = np.tile([0.0, 0.0, 0.9], (40, 1))
    np.savez(base / "amass.npz", poses=poses, trans=trans, betas=np.zeros(16), gender="neutral",
             mocap_framerate=60.0)


def _copy_cmu(base: Path) -> None:
    (base / "cmu").mkdir()
    for name in ("02.asf", "02_01.amc"):
        shutil.copyfile(SHARED_CMU / name, base / "cmu" / name)


#: Input name (a path under the inputs folder) → (the inputs it is made from, how it is made).
INPUTS: dict[str, tuple[tuple[str, ...], Callable[[Path], None]]] = {
    "ds": ((), _make_dataset),
    "obs": (("ds",), _perceive),
    "pred": (("obs",), _predict),
    "results.json": (("pred",), _score),
    "motion.npz": ((), _sample_motion),
    "clip.bvh": (("motion.npz",), _write_bvh),
    "amass.npz": ((), _write_amass),
    "cmu": ((), _copy_cmu),
}
#: Records of the inputs that hold absolute paths of other inputs (rewritten to a case's own copies).
RECORDS = ("obs/observations.json", "pred/method.json", "results.json")


def inputs_in_order(names: Iterable[str]) -> list[str]:
    """``names`` and what they are made from, each after its own inputs."""
    order: list[str] = []

    def visit(name: str) -> None:
        if name not in order:
            for dep in INPUTS[name][0]:
                visit(dep)
            order.append(name)
    for name in sorted(names):
        visit(name)
    return order


def copy_inputs(base: Path, folder: Path, names: Sequence[str]) -> None:
    """Copy ``names`` from ``base`` into ``folder``; records naming a copied input name the copy."""
    for name in names:
        (shutil.copytree if (base / name).is_dir() else shutil.copyfile)(base / name, folder / name)
    for record in RECORDS:
        path = folder / record
        if path.is_file():
            text = path.read_text()
            for name in names:
                text = text.replace(f'"{base / name}', f'"{folder / name}')
            path.write_text(text)


# -- running a case --------------------------------------------------------------------------------------

def case_environment(folder: Path, extra: Iterable[tuple[str, str]]) -> dict[str, str]:
    """The environment of a command: this one without asset search paths, one thread per library."""
    env = {k: v for k, v in os.environ.items() if k not in ("HCM_ASSET_PATH", "HCM_BASELINE_METHODS")}
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLCONFIGDIR=str(folder / ".mpl"), COLUMNS="200")
    env.update(extra)
    return env


def snapshot(path: Path) -> dict[str, str]:
    """sha256 of the file at ``path``, or of every file under the folder there, by relative name."""
    if path.is_file():
        return {".": hashlib.sha256(path.read_bytes()).hexdigest()}
    if path.is_dir():
        return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(path.rglob("*")) if p.is_file()}
    return {}


def message_lines(stderr: str) -> list[str]:
    """The lines of ``stderr`` that make the message (not blank, not a documented notice)."""
    return [line for line in (s.strip() for s in stderr.splitlines()) if line and not line.startswith(NOTICES)]


def shorten(text: str, folder: Path, base: Path) -> str:
    """``text`` with the case folder dropped and the inputs folder written ``BASE``."""
    return (text.replace(f"{folder}/", "").replace(str(folder), ".")
            .replace(f"{base}/", f"{BASE_LABEL}/").replace(str(base), BASE_LABEL))


def judge(case: Case, status: int | None, stdout: str, stderr: str, changed: list[str]) -> tuple[str, list[str]]:
    """The message shown for a case and why its row fails (nothing: as expected)."""
    lines = message_lines(stderr)
    if case.status == 1:  # a failed hcm-check: the report on stdout, its first failure is the message
        message = next((s for s in stdout.splitlines() if s.startswith("FAIL ")), lines[0] if lines else "")
    else:
        message = lines[0] if lines else "(nothing on stderr)"
    problems = []
    if status is None:
        problems.append(f"ran past {case.timeout:.0f} s")
    elif status != case.status:
        problems.append(f"exit {status}, expected {case.status}")
    if "Traceback" in stdout or "Traceback" in stderr:
        problems.append("traceback")
    if case.status == 1 and lines:
        problems.append("stderr not empty")
    elif case.status != 1 and len(lines) != 1:
        problems.append(f"{len(lines)} lines on stderr")
    wanted = (case.names,) if isinstance(case.names, str) else case.names
    problems.extend(f"does not name {w!r}" for w in wanted if w not in message)
    problems.extend(f"{path} changed" for path in changed)
    return message, problems


def _as_reader(argv: list[str], folder: Path) -> list[str]:
    """``argv`` run as a user the permissions apply to: root reads every file, so ``nobody``, who may write
    in the case folder and pass through the two folders above it (``WORK/cases/NNN``, made here)."""
    if os.geteuid() != 0:
        return argv
    os.chmod(folder, 0o777)
    for above in (folder.parent, folder.parent.parent):
        os.chmod(above, above.stat().st_mode | 0o755)
    return ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups", "--", *argv]


def run_case(index: int, case: Case, base: Path, folder: Path) -> Outcome:
    """Copy the inputs, break them, run the command and judge what it did."""
    folder.mkdir(parents=True)
    copy_inputs(base, folder, case.needs)
    for breaker in case.prepare:
        breaker(folder)
    before = {rel: snapshot(folder / rel) for rel in case.keep}
    argv = [console_script(case.command), *shlex.split(case.args)]
    if case.unreadable:
        argv = _as_reader(argv, folder)
    env = case_environment(folder, case.env)
    if case.unreadable:
        env["HOME"] = str(folder)
    start = time.perf_counter()
    try:
        r = subprocess.run(argv, cwd=folder, env=env, capture_output=True, text=True, timeout=case.timeout,
                           stdin=subprocess.DEVNULL)
        status, stdout, stderr = r.returncode, r.stdout, r.stderr
    except subprocess.TimeoutExpired as e:
        status = None
        stdout, stderr = (_text(e.stdout), _text(e.stderr))
    seconds = time.perf_counter() - start
    changed = [rel for rel, snap in before.items() if snapshot(folder / rel) != snap]
    message, problems = judge(case, status, shorten(stdout, folder, base), shorten(stderr, folder, base), changed)
    return Outcome(index, case, status, message, problems, seconds)


def _text(data: bytes | str | None) -> str:
    return data.decode(errors="replace") if isinstance(data, bytes) else (data or "")


class Inputs:
    """The valid inputs, made once in ``base`` (in dependency order) before the cases that need them."""

    def __init__(self, base: Path):
        self.base = base
        self._lock = threading.Lock()

    def make(self, names: Iterable[str], say: Callable[[str], None] = lambda s: None) -> None:
        with self._lock:
            for name in inputs_in_order(names):
                if not (self.base / name).exists():
                    start = time.perf_counter()
                    INPUTS[name][1](self.base)
                    say(f"made {name} in {time.perf_counter() - start:.0f} s")


def run_cases(cases: Sequence[Case], work: Path, *, jobs: int = 1, progress: bool = True,
              indices: Sequence[int] | None = None) -> list[Outcome]:
    """Make the inputs ``cases`` need in ``work/inputs`` (those already there are used as they are), run the
    cases in ``work/cases/NNN`` (``jobs`` at once) and return their outcomes in the order of ``cases``;
    ``indices`` are the row numbers (default 1, 2, …)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    indices = list(indices or range(1, len(cases) + 1))
    base = work / "inputs"
    base.mkdir(parents=True, exist_ok=True)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, transient=True, disable=not progress, console=_stderr_console()) as bar:
        Inputs(base).make({n for c in cases for n in c.needs}, say=bar.console.log)
        task = bar.add_task("cases", total=len(cases))
        outcomes: list[Outcome] = []
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(run_case, i, c, base, work / "cases" / f"{i:03d}") for i, c in zip(indices, cases)]
            for future in as_completed(futures):
                outcome = future.result()
                outcomes.append(outcome)
                if not outcome.ok:
                    bar.console.log(f"#{outcome.index} {outcome.case.command_line}: {'; '.join(outcome.problems)}")
                bar.advance(task)
    return sorted(outcomes, key=lambda o: o.index)


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True, soft_wrap=True)


# -- the table ---------------------------------------------------------------------------------------------

def _code(text: str) -> str:
    """``text`` as a Markdown code span that is safe inside a table cell."""
    text = text.replace("|", "\\|")
    fence = "``" if "`" in text else "`"
    pad = " " if fence == "``" else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def _cell(text: str, limit: int = 300) -> str:
    text = text if len(text) <= limit else text[: limit - 1] + "…"
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def markdown_table(outcomes: Sequence[Outcome]) -> str:
    """One section per command, one row per case: number, case, command line, exit status, message, verdict."""
    sections: dict[str, list[Outcome]] = {}
    for o in outcomes:
        sections.setdefault(o.case.command, []).append(o)
    out: list[str] = []
    for command, rows in sections.items():
        out += [f"## {command}", "", "| # | case | command line | exit | message | |", "|---|---|---|---|---|---|"]
        for o in rows:
            status = "killed" if o.status is None else str(o.status)
            verdict = "ok" if o.ok else "**FAIL**: " + _cell("; ".join(o.problems))
            out.append(f"| {o.index} | {_cell(o.case.what)} | {_code(o.case.shown)} | {status} | "
                       f"{_cell(o.message)} | {verdict} |")
        out.append("")
    return "\n".join(out)


def summary_line(outcomes: Sequence[Outcome], seconds: float, jobs: int) -> str:
    failed = sum(not o.ok for o in outcomes)
    return (f"{len(outcomes)} cases, {len(outcomes) - failed} as expected, {failed} failed "
            f"({seconds:.0f} s with --jobs {jobs})")


def _git(*args: str) -> str:
    r = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else ""


def document(table: str, summary: str, *, jobs: int, skipped: str) -> str:
    """docs/reliability.md: what the table is, how it was made, at which commit, then the table."""
    commit = _git("rev-parse", "--short", "HEAD") or "an unknown commit"
    dirty = " with uncommitted changes" if _git("status", "--porcelain", "--untracked-files=no") else ""
    return "\n".join([
        "# Reliability: bad input to every command",
        "",
        "Every row is one bad input given to one command, run for real by `benchmarks/reliability.py`: it makes",
        "small valid inputs with the commands themselves (a one-sequence dataset of 160×90 × 8 frames at",
        "preview quality, its observations, the direct baseline's predictions and their `results.json`, motion",
        "files), copies the ones a case needs into a folder of its own, breaks them as the case says and runs",
        "the command line there (so its paths are relative; `BASE/` is the folder of the valid inputs, which",
        "records such as `method.json` name by absolute path). The project's rule (issue 16, docs/formats.md):",
        "bad input gets one line on stderr naming the file, the key or the flag and what was expected, exit",
        "status 2, no traceback, and nothing already written is lost; `hcm-check` exits 1 for a damaged frame",
        "file, a failed check ([hcm-check](check.md), \"Exit status\"). A row is `ok` when the command did",
        "exactly that: the expected exit status, no traceback, a message of one line (stderr less the notices",
        "a command prints before it refuses, such as `hcm-eval: scoring against …`) that names what the case",
        "broke, and every file the case put in place beforehand unchanged; otherwise it says what went wrong.",
        f"In the `hcm-generate` rows `$TINY` stands for `{TINY}` (the case's own flags",
        "come after it and win).",
        "",
        f"Printed by `.venv/bin/python benchmarks/reliability.py --jobs {jobs} --write docs/reliability.md`",
        f"at {commit}{dirty}; do not edit it by hand, run the script again. {skipped}".rstrip(),
        "",
        f"**{summary}.**",
        "",
        table,
    ])


def write_document(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary name in the same folder and a rename."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# -- the cases ---------------------------------------------------------------------------------------------

def _cases(command: str, rows: Iterable[tuple], **common: Any) -> list[Case]:
    """Cases of one command from rows ``(what, args, names, {overrides})`` sharing ``common`` fields."""
    out = []
    for what, args, names, *more in rows:
        out.append(Case(command, what, args, names, **{**common, **(more[0] if more else {})}))
    return out


PRED = f"pred/{SEQ}.npz"
OBS_SEQ = f"obs/{SEQ}"
DS_SEQ = f"ds/{SEQ}"
SPEC = f"{DS_SEQ}/spec.json"


def _dataset_damage(prefix: str) -> list[tuple]:
    """Broken ground truth, as rows for any command that reads a dataset (``prefix``: its arguments)."""
    return [
        ("index.json not JSON", prefix, "index.json", {"prepare": (write_text("ds/index.json", "{\"sequences\": ["),)}),
        ("index.json a list", prefix, "index.json", {"prepare": (write_text("ds/index.json", "[]"),)}),
        ("index.json without sequences", prefix, "sequences",
         {"prepare": (json_set("ds/index.json", "sequences", DELETE),)}),
        ("index.json names a sequence '..'", prefix, "..",
         {"prepare": (json_set("ds/index.json", "sequences.0.name", ".."),)}),
        ("index.json names a sequence with no folder", prefix, "seq_00007",
         {"prepare": (json_set("ds/index.json", "sequences.0.name", "seq_00007"),)}),
        ("meta.json cut in half", prefix, "meta.json", {"prepare": (truncate(f"{DS_SEQ}/meta.json"),)}),
        ("meta.json n_frames a string", prefix, "n_frames",
         {"prepare": (json_set(f"{DS_SEQ}/meta.json", "n_frames", "eight"),)}),
        ("camera.npz cut in half", prefix, "camera.npz", {"prepare": (truncate(f"{DS_SEQ}/camera.npz"),)}),
        ("camera.npz without K", prefix, "'K'", {"prepare": (npz_set(f"{DS_SEQ}/camera.npz", "K", DELETE),)}),
        ("camera.npz R_cw not rotations", prefix, "R_cw",
         {"prepare": (npz_set(f"{DS_SEQ}/camera.npz", "R_cw", lambda R: 2 * R),)}),
        ("camera.npz t_cw NaN", prefix, "t_cw", {"prepare": (npz_set(f"{DS_SEQ}/camera.npz", "t_cw", with_nan),)}),
        ("camera.npz one frame short", prefix, "camera.npz",
         {"prepare": (npz_edit(f"{DS_SEQ}/camera.npz", lambda a: {k: v[:-1] for k, v in a.items()}),)}),
        ("people.npz missing", prefix, "people.npz", {"prepare": (remove(f"{DS_SEQ}/people.npz"),)}),
        ("people.npz without person 1", prefix, "p1_",
         {"prepare": (npz_edit(f"{DS_SEQ}/people.npz", lambda a: {k: v for k, v in a.items() if not k.startswith("p1_")}),)}),
        ("people.npz joints_world of 17 joints", prefix, "p0_joints_world",
         {"prepare": (npz_set(f"{DS_SEQ}/people.npz", "p0_joints_world", lambda j: j[:, :17]),)}),
        ("people.npz frames past the end", prefix, "p0_frames",
         {"prepare": (npz_set(f"{DS_SEQ}/people.npz", "p0_frames", lambda f: f + 5),)}),
    ]


def _some(rows: list[tuple], *whats: str, leave_out: bool = False) -> list[tuple]:
    """The rows of ``rows`` with these descriptions (``leave_out``: all the others)."""
    return [row for row in rows if (row[0] in whats) != leave_out]


def eval_cases() -> list[Case]:
    needs = ("pred", "ds")
    rows = [
        ("no such predictions folder", "nowhere --gt ds", "nowhere"),
        ("predictions path is a file", "ds/index.json --gt ds", "index.json"),
        ("predictions folder without seq_*.npz", "empty --gt ds", "empty", {"prepare": (make_dir("empty"),)}),
        ("no --gt and no method.json", "pred", "method.json", {"prepare": (remove("pred/method.json"),)}),
        ("method.json not JSON", "pred", "method.json", {"prepare": (write_text("pred/method.json", "{"),)}),
        ("method.json without dataset", "pred", "dataset", {"prepare": (json_set("pred/method.json", "dataset", DELETE),)}),
        ("method.json dataset null", "pred", "dataset", {"prepare": (json_set("pred/method.json", "dataset", None),)}),
        ("method.json dataset gone", "pred", "dataset",
         {"prepare": (json_set("pred/method.json", "dataset", "/nonexistent/ds"),)}),
        ("method.json names a broken dataset", "pred", "index.json",
         {"prepare": (write_text("ds/index.json", "{"),)}),
        ("no such --gt folder", "pred --gt nowhere", "nowhere"),
        ("--gt a file", "pred --gt pred/method.json", "method.json"),
        ("--gt a folder without index.json", "pred --gt pred", "index.json"),
        ("--out an existing folder", "pred --gt ds --out obs_like", "obs_like",
         {"prepare": (make_dir("obs_like"),), "keep": ("obs_like",)}),
        ("--out inside a file", "pred --gt ds --out pred/method.json/results.json", "method.json",
         {"keep": ("pred/method.json",)}),
        ("bad input keeps an earlier --out", "nowhere --gt ds --out results.json", "nowhere",
         {"prepare": (write_text("results.json", "earlier results"),), "keep": ("results.json",)}),
        ("--bootstrap 0", "pred --gt ds --bootstrap 0", "--bootstrap"),
        ("--bootstrap -1", "pred --gt ds --bootstrap -1", "--bootstrap"),
        ("--bootstrap not a number", "pred --gt ds --bootstrap many", "--bootstrap"),
        ("--min-iou 2", "pred --gt ds --min-iou 2", "--min-iou"),
        ("--min-iou nan", "pred --gt ds --min-iou nan", "--min-iou"),
        ("--min-iou 0", "pred --gt ds --min-iou 0", "--min-iou"),
        ("--chunk 1", "pred --gt ds --chunk 1", "--chunk"),
        ("--workers 0", "pred --gt ds --workers 0", "--workers"),
        ("--seed -1", "pred --gt ds --seed -1", "--seed"),
        ("an unknown flag", "pred --gt ds --frobnicate", "--frobnicate"),
        ("prediction empty", "pred --gt ds", f"{SEQ}.npz", {"prepare": (write_bytes(PRED, b""),)}),
        ("prediction cut in half", "pred --gt ds", f"{SEQ}.npz", {"prepare": (truncate(PRED),)}),
        ("prediction a text file", "pred --gt ds", f"{SEQ}.npz", {"prepare": (write_text(PRED, "R_cw = I\n"),)}),
        ("prediction with a pickled array", "pred --gt ds", "t0_bbox",
         {"prepare": (npz_set(PRED, "t0_bbox", np.array([{"x": 1}], dtype=object)),)}),
        ("prediction without track_ids", "pred --gt ds", "track_ids", {"prepare": (npz_set(PRED, "track_ids", DELETE),)}),
        ("prediction with an unknown key", "pred --gt ds", "t0_joints",
         {"prepare": (npz_set(PRED, "t0_joints", np.zeros(3)),)}),
        ("joints_world of 17 joints", "pred --gt ds", "t0_joints_world",
         {"prepare": (npz_set(PRED, "t0_joints_world", lambda j: j[:, :17]),)}),
        ("joints_world NaN", "pred --gt ds", "t0_joints_world", {"prepare": (npz_set(PRED, "t0_joints_world", with_nan),)}),
        ("frames decreasing", "pred --gt ds", "t0_frames", {"prepare": (npz_set(PRED, "t0_frames", lambda f: f[::-1]),)}),
        ("frames past the sequence", "pred --gt ds", "t0_frames", {"prepare": (npz_set(PRED, "t0_frames", lambda f: f + 8),)}),
        ("bbox inverted", "pred --gt ds", "t0_bbox", {"prepare": (npz_set(PRED, "t0_bbox", lambda b: b[:, [2, 3, 0, 1]]),)}),
        ("track_ids repeated", "pred --gt ds", "track_ids", {"prepare": (npz_set(PRED, "track_ids", [0, 0]),)}),
        ("track_ids names a track with no arrays", "pred --gt ds", "t2_",
         {"prepare": (npz_set(PRED, "track_ids", [0, 1, 2]),)}),
        ("R_cw without t_cw", "pred --gt ds", "t_cw", {"prepare": (npz_set(PRED, "t_cw", DELETE),)}),
        ("R_cw not rotations", "pred --gt ds", "R_cw", {"prepare": (npz_set(PRED, "R_cw", lambda R: 2 * R),)}),
        ("gt_person past the people", "pred --gt ds", "t0_gt_person", {"prepare": (npz_set(PRED, "t0_gt_person", 9),)}),
        ("a prediction of a sequence the dataset lacks", "pred --gt ds", "seq_00099",
         {"prepare": (copy(PRED, "pred/seq_00099.npz"),)}),
        ("--no-strict with nothing left to score", "pred --gt ds --no-strict", f"{SEQ}.npz",
         {"prepare": (write_bytes(PRED, GARBAGE),)}),
        ("prediction unreadable (permissions)", "pred --gt ds", (f"{SEQ}.npz", "Permission denied"),
         {"prepare": (unreadable(PRED),), "unreadable": True}),
        ("index.json unreadable (permissions)", "pred --gt ds", ("index.json", "Permission denied"),
         {"prepare": (unreadable("ds/index.json"),), "unreadable": True}),
        *_some(_dataset_damage("pred --gt ds"), "index.json not JSON", "index.json names a sequence '..'",
               "meta.json cut in half", "camera.npz one frame short", "people.npz without person 1"),
    ]
    return _cases("hcm-eval", rows, needs=needs)


def leaderboard_cases() -> list[Case]:
    R = "results.json"

    def metric(value: Any) -> tuple[Breaker, ...]:
        return (json_set(R, "overall.W-MPJPE", value),)

    rows = [
        ("no such results file", "nowhere.json --out board.md", "nowhere.json"),
        ("results a folder", "pred --out board.md", "pred", {"needs": ("pred",)}),
        ("results empty", f"{R} --out board.md", R, {"prepare": (write_text(R, ""),)}),
        ("results cut in half", f"{R} --out board.md", R, {"prepare": (truncate(R),)}),
        ("results a JSON list", f"{R} --out board.md", R, {"prepare": (write_text(R, "[]"),)}),
        ("results without overall", f"{R} --out board.md", "overall", {"prepare": (json_set(R, "overall", DELETE),)}),
        ("overall a list", f"{R} --out board.md", "overall", {"prepare": (json_set(R, "overall", [1, 2]),)}),
        ("results without per_sequence", f"{R} --out board.md", "per_sequence",
         {"prepare": (json_set(R, "per_sequence", DELETE),)}),
        ("a metric true", f"{R} --out board.md", "W-MPJPE", {"prepare": metric(True)}),
        ("a metric NaN", f"{R} --out board.md", "W-MPJPE", {"prepare": metric(float("nan"))}),
        ("a metric a string", f"{R} --out board.md", "W-MPJPE", {"prepare": metric("12.5")}),
        ("a paper metric missing", f"{R} --out board.md", "W-MPJPE", {"prepare": metric(DELETE)}),
        ("a sequence without metrics", f"{R} --out board.md", SEQ,
         {"prepare": (json_set(R, f"per_sequence.{SEQ}.metrics", DELETE),)}),
        ("results of another dataset", f"{R} other.json --out board.md", "other.json",
         {"prepare": (copy(R, "other.json"),
                      json_edit("other.json", lambda r: {**r, "per_sequence": {"seq_00042": r["per_sequence"][SEQ]}}))}),
        ("--names of the wrong length", f"{R} --names a,b --out board.md", "--names"),
        ("--names empty", f"{R} --names '' --out board.md", "--names"),
        ("--out board.txt", f"{R} --out board.txt", "board.txt"),
        ("--out an existing folder", f"{R} --out board.md", "board.md",
         {"prepare": (make_dir("board.md"),), "keep": ("board.md",)}),
        ("--out inside a file", f"{R} --out {R}/board.md", R, {"keep": (R,)}),
        ("bad input keeps an earlier board", "nowhere.json --out board.md", "nowhere.json",
         {"prepare": (write_text("board.md", "earlier board"),), "keep": ("board.md",)}),
        ("--max-plot-sequences -1", f"{R} --out board.html --max-plot-sequences -1", "--max-plot-sequences"),
        ("no results file", "--out board.md", "results"),
        ("HTML: no such --gt", f"{R} --out board.html --gt nowhere", "nowhere", {"needs": (R, "pred")}),
        ("HTML: the results' dataset gone", f"{R} --out board.html", "config.gt",
         {"prepare": (json_set(R, "config.gt", "/nonexistent/ds"),)}),
        ("HTML: the results' predictions gone", f"{R} --out board.html", "config.predictions",
         {"needs": (R, "ds"), "prepare": (json_set(R, "config.predictions", "/nonexistent/pred"),)}),
        ("HTML: a prediction that does not fit its sequence", f"{R} --out board.html", f"{SEQ}.npz",
         {"needs": (R, "ds", "pred"), "prepare": (npz_set(PRED, "t0_frames", lambda f: f + 8),)}),
        ("method name a list", f"{R} --out board.md", "method", {"prepare": (json_set(R, "method", ["direct"]),)}),
        ("results unreadable (permissions)", f"{R} --out board.md", (R, "Permission denied"),
         {"prepare": (unreadable(R),), "unreadable": True}),
    ]
    return _cases("hcm-leaderboard", rows, needs=(R,))


def check_cases() -> list[Case]:
    frame = lambda kind, ext: f"{DS_SEQ}/{kind}/000003.{ext}"  # noqa: E731
    rows = [
        ("no such dataset", "nowhere", "nowhere", {"needs": ()}),
        ("dataset a file", "ds/index.json", "index.json"),
        ("a folder without index.json", "empty", "index.json", {"prepare": (make_dir("empty"),)}),
        ("index.json names a sequence 'a/b'", "ds", "a/b", {"prepare": (json_set("ds/index.json", "sequences.0.name", "a/b"),)}),
        ("--stride 0", "ds --stride 0", "--stride"),
        ("--stride not a number", "ds --stride x", "--stride"),
        ("--sequences a name the dataset lacks", "ds --sequences seq_00009", "seq_00009"),
        ("scene_static.npz cut in half", "ds", "scene_static.npz", {"prepare": (truncate(f"{DS_SEQ}/scene_static.npz"),)}),
        ("scene_static.npz without extent", "ds", "extent",
         {"prepare": (npz_set(f"{DS_SEQ}/scene_static.npz", "extent", DELETE),)}),
        ("scene_static.npz an unknown obstacle shape", "ds", "primitive_shape",
         {"prepare": (npz_set(f"{DS_SEQ}/scene_static.npz", "primitive_shape", lambda s: np.full_like(s, "cone")),)}),
        ("an rgb frame missing", "ds", "rgb", {"prepare": (remove(frame("rgb", "png")),), "status": 1}),
        ("a depth frame cut in half", "ds", "depth", {"prepare": (truncate(frame("depth", "exr")),), "status": 1}),
        ("a mask cut in half", "ds", "mask", {"prepare": (truncate(frame("masks", "png")),), "status": 1}),
        ("scene.usdc random bytes", "ds", "scene.usdc",
         {"prepare": (write_bytes(f"{DS_SEQ}/scene.usdc", GARBAGE),), "status": 1}),
        ("--json an existing folder", "ds --json report", "report", {"prepare": (make_dir("report"),), "keep": ("report",)}),
        ("--json inside a file", "ds --json ds/index.json/report.json", "index.json", {"keep": ("ds/index.json",)}),
        ("bad input keeps an earlier --json", "ds --stride 0 --json report.json", "--stride",
         {"prepare": (write_text("report.json", "earlier report"),), "keep": ("report.json",)}),
        ("camera.npz unreadable (permissions)", "ds", ("camera.npz", "Permission denied"),
         {"prepare": (unreadable(f"{DS_SEQ}/camera.npz"),), "unreadable": True}),
        *_some(_dataset_damage("ds"), "index.json a list", "index.json without sequences", "camera.npz t_cw NaN",
               "people.npz missing", "people.npz frames past the end", leave_out=True),
    ]
    return _cases("hcm-check", rows, needs=("ds",))


def perceive_cases() -> list[Case]:
    rows = [
        ("no such dataset", "nowhere --out obs", "nowhere", {"needs": ()}),
        ("dataset a file", "ds/index.json --out obs", "index.json"),
        ("a folder without index.json", "empty --out obs", "index.json", {"prepare": (make_dir("empty"),)}),
        ("--out an existing file", "ds --out taken", "taken",
         {"prepare": (write_text("taken", "keep me"),), "keep": ("taken",)}),
        ("--out inside a file", "ds --out ds/index.json/obs", "index.json", {"keep": ("ds/index.json",)}),
        ("--noise an unknown preset", "ds --out obs --noise loud", "--noise"),
        ("--slam an unknown kind", "ds --out obs --slam orb", "--slam"),
        ("--sequences a name the dataset lacks", "ds --out obs --sequences seq_00009", "seq_00009"),
        ("--sequences '..'", "ds --out obs --sequences ..", ".."),
        ("--sequences unknown keeps earlier observations", "ds --out obs --noise low --sequences seq_00009", "seq_00009",
         {"needs": ("ds", "obs"), "keep": ("obs",)}),
        ("--seed -1", "ds --out obs --seed -1", "--seed"),
        ("scene_static.npz random bytes", "ds --out obs", "scene_static.npz",
         {"prepare": (write_bytes(f"{DS_SEQ}/scene_static.npz", GARBAGE),)}),
        ("--slam colmap without rgb frames", "ds --out obs --slam colmap", "rgb", {"prepare": (remove(f"{DS_SEQ}/rgb"),)}),
        ("people.npz unreadable (permissions)", "ds --out obs", ("people.npz", "Permission denied"),
         {"prepare": (unreadable(f"{DS_SEQ}/people.npz"),), "unreadable": True}),
        *_some(_dataset_damage("ds --out obs"), "index.json not JSON", "camera.npz R_cw not rotations",
               "people.npz joints_world of 17 joints"),
    ]
    return _cases("hcm-perceive", rows, needs=("ds",))


def baseline_cases() -> list[Case]:
    common = "--obs obs --out new_pred"
    tracks = f"{OBS_SEQ}/tracks.npz"
    slam = f"{OBS_SEQ}/slam.npz"
    intrinsics = f"{OBS_SEQ}/intrinsics.npz"
    rows = [
        ("no method", "", "METHOD", {"needs": ()}),
        ("an unknown method", f"magic {common}", "magic"),
        ("no such --obs", "direct --obs nowhere --out new_pred", "nowhere", {"needs": ()}),
        ("--obs a file", "direct --obs obs/observations.json --out new_pred", "observations.json"),
        ("--obs without sequences", "direct --obs empty --out new_pred", "empty", {"prepare": (make_dir("empty"),)}),
        ("--out an existing file", "direct --obs obs --out taken", "taken",
         {"prepare": (write_text("taken", "keep me"),), "keep": ("taken",)}),
        ("--out inside a file", "direct --obs obs --out obs/observations.json/pred", "observations.json",
         {"keep": ("obs/observations.json",)}),
        ("--workers 0", f"direct {common} --workers 0", "--workers"),
        ("--device tpu", f"direct {common} --device tpu", "--device"),
        ("--seed -1", f"direct {common} --seed -1", "--seed"),
        ("--seed past 2**64", f"direct {common} --seed 99999999999999999999999", "--seed"),
        ("resume with another --seed", "direct --obs obs --out pred --seed 3", "seed",
         {"needs": ("obs", "pred"), "keep": ("pred",)}),
        ("tracks.npz cut in half", f"direct {common}", "tracks.npz", {"prepare": (truncate(tracks),)}),
        ("tracks.npz without track_ids", f"direct {common}", "track_ids", {"prepare": (npz_set(tracks, "track_ids", DELETE),)}),
        ("keypoints of 17 joints", f"direct {common}", "t0_keypoints_2d",
         {"prepare": (npz_set(tracks, "t0_keypoints_2d", lambda k: k[:, :17]),)}),
        ("cam_transl NaN", f"direct {common}", "t0_cam_transl", {"prepare": (npz_set(tracks, "t0_cam_transl", with_nan),)}),
        ("track frames past the end", f"direct {common}", "t0_frames", {"prepare": (npz_set(tracks, "t0_frames", lambda f: f + 8),)}),
        ("slam.npz a frame short", f"direct {common}", "slam.npz",
         {"prepare": (npz_edit(slam, lambda a: {**a, "R_wc": a["R_wc"][:-1], "t_wc": a["t_wc"][:-1],
                                                "registered": a["registered"][:-1]}),)}),
        ("slam.npz R_wc not rotations", f"direct {common}", "R_wc", {"prepare": (npz_set(slam, "R_wc", lambda R: 2 * R),)}),
        ("point_obs names a point that is not there", f"direct {common}", "point_obs",
         {"prepare": (npz_set(slam, "point_obs", lambda p: np.concatenate([p[:, :1], p[:, 1:2] + 10**6, p[:, 2:]], 1)),)}),
        ("intrinsics.npz missing (old observations)", f"direct {common}", "intrinsics", {"prepare": (remove(intrinsics),)}),
        ("K not upper triangular", f"direct {common}", "'K'",
         {"prepare": (npz_set(intrinsics, "K", lambda K: K + np.eye(3)[::-1]),)}),
        ("image_size negative", f"direct {common}", "image_size", {"prepare": (npz_set(intrinsics, "image_size", [-160, 90]),)}),
        ("meta.json not JSON", f"direct {common}", "meta.json", {"prepare": (write_text(f"{OBS_SEQ}/meta.json", "{"),)}),
        ("observations.json not JSON", f"direct {common}", "observations.json",
         {"prepare": (write_text("obs/observations.json", "{"),)}),
        ("$HCM_BASELINE_METHODS malformed", f"direct {common}", "HCM_BASELINE_METHODS",
         {"env": (("HCM_BASELINE_METHODS", "garbage"),)}),
        ("$HCM_BASELINE_METHODS names a missing module", f"mine {common}", "nosuchmodule",
         {"env": (("HCM_BASELINE_METHODS", "mine=nosuchmodule:METHOD"),)}),
        ("pace --steps -1", f"pace {common} --steps -1", "--steps"),
        ("pace --stages 9", f"pace {common} --stages 9", "--stages"),
        ("pace --config missing", f"pace {common} --config nowhere.json", "nowhere.json"),
        ("pace --config not JSON", f"pace {common} --config bad.json", "bad.json", {"prepare": (write_text("bad.json", "{"),)}),
        ("glamr --steps -1", f"glamr {common} --steps -1", "--steps"),
        ("glamr --lr 0", f"glamr {common} --lr 0", "--lr"),
        ("glamr without intrinsics.npz", f"glamr {common}", "intrinsics", {"prepare": (remove(intrinsics),)}),
        ("slahmr --chunk-size 0", f"slahmr {common} --chunk-size 0", "--chunk-size"),
        ("slahmr --root-iters -1", f"slahmr {common} --root-iters -1", "--root-iters"),
        ("slahmr without slam.npz", f"slahmr {common}", "slam", {"prepare": (remove(slam),)}),
        ("tracks.npz unreadable (permissions)", f"direct {common}", ("tracks.npz", "Permission denied"),
         {"prepare": (unreadable(tracks),), "unreadable": True}),
    ]
    return _cases("hcm-baseline", rows, needs=("obs",))


def _spec_user_scene(path: str) -> Breaker:
    return json_edit(SPEC, lambda s: {**s, "scene": {**s["scene"], "family": "user", "path": path, "sha256": "0" * 64}})


def _spec_motion_file(s: dict) -> dict:
    source = {"kind": "file", "path": "motion.npz", "sha256": "0" * 64, "start": 0, "n_frames": 8, "fps": 30.0}
    s["people"][0]["motion_source"] = source
    return s


def generate_cases() -> list[Case]:
    def tiny(flags: str, out: str = "new_ds") -> str:
        return f"--out {out} {TINY} {flags}".rstrip()

    rows = [
        ("--out an existing file", tiny("", "taken"), "taken", {"prepare": (write_text("taken", "keep me"),), "keep": ("taken",)}),
        ("--out inside a file", tiny("", "taken/ds"), "taken", {"prepare": (write_text("taken", "keep me"),), "keep": ("taken",)}),
        ("--n 0", tiny("--n 0"), "--n"),
        ("--n not a number", tiny("--n some"), "--n"),
        ("--frames 3", tiny("--frames 3"), "--frames"),
        ("--resolution wide", tiny("--resolution wide"), "--resolution"),
        ("--resolution 0x0", tiny("--resolution 0x0"), "--resolution"),
        ("--resolution 99999x90", tiny("--resolution 99999x90"), "--resolution"),
        ("--fps 0", tiny("--fps 0"), "--fps"),
        ("--fps nan", tiny("--fps nan"), "--fps"),
        ("--people 0-2", tiny("--people 0-2"), "--people"),
        ("--people 3-1", tiny("--people 3-1"), "--people"),
        ("--camera drone", tiny("--camera drone"), "--camera"),
        ("--scenes moon", tiny("--scenes moon"), "--scenes"),
        ("--scenes a missing .usd", tiny("--scenes missing.usd"), "--scenes"),
        ("--motions a missing folder", tiny("--motions nowhere"), "--motions"),
        ("--motions a file", tiny("--motions motion.npz"), "--motions", {"needs": ("motion.npz",)}),
        ("--motions a folder without motions", tiny("--motions empty"), "empty", {"prepare": (make_dir("empty"),)}),
        ("--motions a folder with a broken motion", tiny("--motions mine"), "bad.npz",
         {"prepare": (write_text("mine/bad.npz", "not a motion"),)}),
        ("--workers 0", tiny("--workers 0"), "--workers"),
        ("--shard 2/2", tiny("--shard 2/2"), "--shard"),
        ("--only an index not below --n", tiny("--n 2 --only 2"), "--only"),
        ("--only not a list", tiny("--only first"), "--only"),
        ("--scheduler not an address", tiny("--scheduler nowhere://x"), "--scheduler"),
        ("--samples 0", tiny("--samples 0"), "--samples"),
        ("--seed -1", tiny("--seed -1"), "--seed"),
        ("--quality best", tiny("--quality best"), "--quality"),
        ("--motion-blur with preview", tiny("--motion-blur 0.5"), "--motion-blur"),
        ("--motion-blur 2", tiny("--quality final --motion-blur 2"), "--motion-blur"),
        ("--motion-blur nan", tiny("--quality final --motion-blur nan"), "--motion-blur"),
        ("resume with --hair", tiny("--people 2-2 --hair", "ds"), "hair", {"needs": ("ds",), "keep": ("ds",)}),
        ("resume with another --seed", tiny("--seed 5 --people 2-2", "ds"), "seed", {"needs": ("ds",), "keep": ("ds",)}),
        ("resume at another --quality", tiny("--n 2 --people 2-2 --quality final", "ds"), "preview",
         {"needs": ("ds",), "keep": ("ds",)}),
        ("resume over a broken index.json", tiny("--people 2-2", "ds"), "index.json",
         {"needs": ("ds",), "prepare": (write_text("ds/index.json", "{"),), "keep": ("ds",)}),
        ("--from-spec missing", "--from-spec nowhere.json --out new_ds", "nowhere.json"),
    ]
    spec_rows = [
        ("--from-spec a folder", f"--from-spec {DS_SEQ} --out new_ds", DS_SEQ),
        ("--from-spec not JSON", f"--from-spec {SPEC} --out new_ds", "spec.json", {"prepare": (write_text(SPEC, "{"),)}),
        ("spec name '..'", f"--from-spec {SPEC} --out new_ds", "name", {"prepare": (json_set(SPEC, "name", ".."),)}),
        ("spec of another schema", f"--from-spec {SPEC} --out new_ds", "schema",
         {"prepare": (json_set(SPEC, "schema", "hcm-spec/0"),)}),
        ("spec without camera", f"--from-spec {SPEC} --out new_ds", "camera", {"prepare": (json_set(SPEC, "camera", DELETE),)}),
        ("spec n_frames a string", f"--from-spec {SPEC} --out new_ds", "n_frames",
         {"prepare": (json_set(SPEC, "n_frames", "eight"),)}),
        ("spec people an object", f"--from-spec {SPEC} --out new_ds", "people", {"prepare": (json_set(SPEC, "people", {}),)}),
        ("spec motion file of another sha256", f"--from-spec {SPEC} --out new_ds", "sha256",
         {"prepare": (copy("motion.npz", f"{DS_SEQ}/motion.npz"), json_edit(SPEC, _spec_motion_file)),
          "needs": ("ds", "motion.npz")}),
        ("spec user scene an absolute path", f"--from-spec {SPEC} --out new_ds", "scene.path",
         {"prepare": (_spec_user_scene("/etc/passwd"),)}),
        ("spec user scene outside its folder", f"--from-spec {SPEC} --out new_ds", "scene.path",
         {"prepare": (_spec_user_scene("../../scene.usda"),)}),
        ("--from-spec --out an existing file", f"--from-spec {SPEC} --out taken", "taken",
         {"prepare": (write_text("taken", "keep me"),), "keep": ("taken",)}),
    ]
    return [*_cases("hcm-generate", rows), *_cases("hcm-generate", spec_rows, needs=("ds",))]


def motion_cases() -> list[Case]:
    A = "amass.npz"
    rows = [
        ("no subcommand", "", "command"),
        ("convert: no such file", "convert nowhere.bvh --out m.npz", "nowhere.bvh"),
        ("convert: an unknown format", "convert clip.txt --out m.npz", "clip.txt", {"prepare": (write_text("clip.txt", "x"),)}),
        ("convert: an AMC clip without its ASF", "convert 02_01.amc --out m.npz", "--asf",
         {"needs": ("cmu",), "prepare": (copy("cmu/02_01.amc", "02_01.amc"),)}),
        ("convert: ASF cut in half", "convert cmu/02_01.amc --asf cmu/02.asf --out m.npz", "02.asf",
         {"needs": ("cmu",), "prepare": (truncate("cmu/02.asf", 0.3),)}),
        ("convert: AMC random bytes", "convert cmu/02_01.amc --asf cmu/02.asf --out m.npz", "02_01.amc",
         {"needs": ("cmu",), "prepare": (write_bytes("cmu/02_01.amc", GARBAGE),)}),
        ("convert: a BVH clip with --asf", "convert clip.bvh --asf x.asf --out m.npz", "--asf", {"needs": ("clip.bvh",)}),
        ("convert: BVH empty", "convert clip.bvh --out m.npz", "clip.bvh", {"prepare": (write_text("clip.bvh", ""),)}),
        ("convert: BVH cut in half", "convert clip.bvh --out m.npz", "clip.bvh",
         {"needs": ("clip.bvh",), "prepare": (truncate("clip.bvh", 0.2),)}),
        ("convert: BVH frame rate 0", "convert clip.bvh --out m.npz", "clip.bvh",
         {"needs": ("clip.bvh",), "prepare": (_bvh_frame_time("0"),)}),
        ("convert: AMASS without poses", f"convert {A} --out m.npz", "poses", {"needs": (A,), "prepare": (npz_set(A, "poses", DELETE),)}),
        ("convert: AMASS poses of 10 values", f"convert {A} --out m.npz", "poses",
         {"needs": (A,), "prepare": (npz_set(A, "poses", lambda p: p[:, :10]),)}),
        ("convert: AMASS poses NaN", f"convert {A} --out m.npz", "poses", {"needs": (A,), "prepare": (npz_set(A, "poses", with_nan),)}),
        ("convert: AMASS frame rate 0", f"convert {A} --out m.npz", "mocap_framerate",
         {"needs": (A,), "prepare": (npz_set(A, "mocap_framerate", 0.0),)}),
        ("convert: --out m.txt", f"convert {A} --out m.txt", "m.txt", {"needs": (A,)}),
        ("convert: --out an existing folder", f"convert {A} --out m.npz", "m.npz",
         {"needs": (A,), "prepare": (make_dir("m.npz"),), "keep": ("m.npz",)}),
        ("sample: an unknown family", "sample moonwalk --seed 0 --out m.npz", "moonwalk"),
        ("sample: --seed -1", "sample walk_straight --seed -1 --out m.npz", "--seed"),
        ("sample: --out m.png", "sample walk_straight --seed 0 --out m.png", "m.png"),
        ("sample: --out inside a file", "sample walk_straight --seed 0 --out taken/m.npz", "taken",
         {"prepare": (write_text("taken", "keep me"),), "keep": ("taken",)}),
        ("preview: no such file", "preview nowhere.npz --out p.png", "nowhere.npz"),
        ("preview: motion without transl", "preview motion.npz --out p.png", "transl",
         {"needs": ("motion.npz",), "prepare": (npz_set("motion.npz", "transl", DELETE),)}),
        ("preview: a text file", "preview motion.npz --out p.png", "motion.npz", {"prepare": (write_text("motion.npz", "x"),)}),
        ("preview: --out p.txt", "preview motion.npz --out p.txt", "p.txt", {"needs": ("motion.npz",)}),
        ("preview: --out an existing folder", "preview motion.npz --out p.png", "p.png",
         {"needs": ("motion.npz",), "prepare": (make_dir("p.png"),), "keep": ("p.png",)}),
    ]
    return _cases("hcm-motion", rows)


def _bvh_frame_time(value: str) -> Breaker:
    def apply(folder: Path) -> None:
        path = folder / "clip.bvh"
        lines = [f"Frame Time: {value}" if s.startswith("Frame Time:") else s for s in path.read_text().splitlines()]
        path.write_text("\n".join(lines) + "\n")
    return apply


def _one_frame_motion(folder: Path) -> None:
    npz_edit("motion.npz", lambda a: {k: v[:1] if v.ndim and len(v) > 1 else v for k, v in a.items()})(folder)


def train_prior_cases() -> list[Case]:
    rows = [
        ("neither --out nor --evaluate", "", "--out"),
        ("--out an existing folder", "--out prior.pt", "prior.pt", {"prepare": (make_dir("prior.pt"),), "keep": ("prior.pt",)}),
        ("--out prior.txt", "--out prior.txt", "prior.txt"),
        ("--clips 0", "--clips 0 --out prior.pt", "clips"),
        ("--epochs 0", "--epochs 0 --out prior.pt", "epochs"),
        ("--size xl", "--size xl --out prior.pt", "size"),
        ("--lr nan", "--lr nan --out prior.pt", "lr"),
        ("--logvar-init nan", "--logvar-init nan --out prior.pt", "logvar"),
        ("--threads 0", "--threads 0 --out prior.pt", "--threads"),
        ("--seed -1", "--seed -1 --out prior.pt", "seed"),
        ("--motions a missing folder", "--motions nowhere --out prior.pt", "nowhere"),
        ("a broken checkpoint to resume", "--out prior.pt --clips 8 --epochs 1", "prior.ckpt",
         {"prepare": (write_text("prior.ckpt", "not a checkpoint"),), "keep": ("prior.ckpt",)}),
        ("--evaluate no such file", "--evaluate nowhere.npz", "nowhere.npz"),
        ("--evaluate a 1-frame motion", "--evaluate motion.npz", "motion.npz",
         {"needs": ("motion.npz",), "prepare": (_one_frame_motion,)}),
        ("--evaluate a motion with NaN", "--evaluate motion.npz", "motion.npz",
         {"needs": ("motion.npz",), "prepare": (npz_set("motion.npz", "body_pose", with_nan),)}),
        ("--weights missing", "--evaluate motion.npz --weights nowhere.pt", "nowhere.pt", {"needs": ("motion.npz",)}),
        ("--weights random bytes", "--evaluate motion.npz --weights w.pt", "w.pt",
         {"needs": ("motion.npz",), "prepare": (write_bytes("w.pt", GARBAGE),)}),
        ("--fit-steps -1", "--evaluate motion.npz --fit-steps -1", "--fit-steps", {"needs": ("motion.npz",)}),
    ]
    return _cases("hcm-train-prior", rows, timeout=180.0)


def all_cases() -> list[Case]:
    """Every case, command by command."""
    return [*eval_cases(), *leaderboard_cases(), *check_cases(), *perceive_cases(), *baseline_cases(),
            *generate_cases(), *motion_cases(), *train_prior_cases()]


def selected_cases(only: str | None) -> tuple[list[int], list[Case], str]:
    """The cases to run (those whose command line or description contains ``only``), their row numbers
    in the whole table, and a sentence on the cases left out for want of shared data."""
    cases = all_cases()
    skipped = ""
    if not SHARED_CMU.is_dir():
        n = sum("cmu" in c.needs for c in cases)
        cases = [c for c in cases if "cmu" not in c.needs]
        skipped = f"{n} CMU cases were left out: no {SHARED_CMU}."
    rows = [(i, c) for i, c in enumerate(cases, 1) if only is None or only in c.command_line or only in c.what]
    return [i for i, _ in rows], [c for _, c in rows], skipped


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=1, help="cases run at once (default 1; at most 2 here)")
    ap.add_argument("--only", help="run only the cases whose command line or description contains this")
    ap.add_argument("--keep", type=Path, help="work here and keep it: DIR/inputs (made once, used again by a "
                    "later run) and DIR/cases (each run's, replaced)")
    ap.add_argument("--write", type=Path, help="write the table as this Markdown file (docs/reliability.md)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs: expected 1 or more, got {args.jobs}")
    indices, cases, skipped = selected_cases(args.only)
    if not cases:
        ap.error(f"--only {args.only!r}: no case matches")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hcm-reliability-") as tmp:
        work = args.keep or Path(tmp)
        shutil.rmtree(work / "cases", ignore_errors=True)  # an earlier run's; its inputs are used again
        outcomes = run_cases(cases, work, jobs=args.jobs, progress=not args.quiet, indices=indices)
    summary = summary_line(outcomes, time.perf_counter() - start, args.jobs)
    by_command: dict[str, float] = {}
    for o in outcomes:
        by_command[o.case.command] = by_command.get(o.case.command, 0.0) + o.seconds
    print("seconds of the cases, by command: " + ", ".join(f"{c} {t:.0f}" for c, t in by_command.items()),
          file=sys.stderr)
    table = markdown_table(outcomes)
    print(table)
    print(summary)
    if skipped:
        print(skipped)
    if args.write:
        write_document(args.write, document(table, summary, jobs=args.jobs, skipped=skipped))
        print(f"written to {args.write}", file=sys.stderr)
    return 0 if all(o.ok for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
