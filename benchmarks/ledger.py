"""A benchmark's ledger: every sequence's scores, kept across machines, so a run of many hours can be
made a few sequences at a time.

A 25-sequence PACE run takes hours on two cores, and a machine (with its data) may not outlive the
session that started it. The ledger is a JSON file (committed; ``benchmarks/ledgers/``) that keeps, per
method and per sequence, what the table needs: each row's per-metric ``(sum, count)`` pairs
(:meth:`evaluation.evaluate.SequenceResult.sums_counts`), which pool to exactly the figures ``hcm-eval``
prints for the same folders (:func:`evaluation.evaluate.pooled_from_sums`). A record is used only where
what made it is what would make it again (docs/pace.md, "The ledger"):

- the dataset: the ledger is for one generator block of ``index.json`` (version, schema, config); where
  the sequence is on this machine, the sha256 of its ``spec.json``, ``camera.npz`` and ``people.npz``
  must match too (a sequence is a pure function of the config and its index, so the others are the
  same sequences: ``hcm-generate --only`` makes just the ones still missing);
- the observations: the sha256 of the sequence's ``tracks.npz``, ``slam.npz`` and ``intrinsics.npz``
  where they are here;
- the method: its name, options, seed and noise preset, and the code: the sha256 of every file of this
  repository that importing the method, the perception and the evaluator loads, the prior's weights, and
  the versions of numpy, scipy, torch and anny; every file of ``hcm/``, ``baselines/prior/`` and
  ``baselines/perception/`` counts too (a method loads the body model and the prior's networks when it
  runs, not when it is imported). Other code changes no record; a change in that code
  makes the method's records stale (they are dropped, with the files that changed named).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import json
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hcm.errors import FormatError, HCMInputError
from hcm.io.atomic import file_sha256, write_json
from hcm.io.validate import load_json

REPO = Path(__file__).resolve().parents[1]
LEDGER_FORMAT = "hcm-bench-ledger"
LEDGER_VERSION = 1
#: Files whose bytes identify a sequence's ground truth and its observations (those present are hashed).
GT_FILES = ("spec.json", "camera.npz", "people.npz")
OBS_FILES = ("tracks.npz", "slam.npz", "intrinsics.npz")
#: The repository's own packages (the folders whose loaded files count).
PROJECT_PACKAGES = ("hcm", "baselines", "evaluation", "generator", "benchmarks")
#: Modules whose loaded files make a method's figures: the method is added by name.
CODE_MODULES = ("baselines.runner", "baselines.perception.perceive", "evaluation.evaluate")
PACKAGES = ("numpy", "scipy", "torch", "anny")
#: Folders whose every file counts (what a method loads lazily, when it runs: the body model, the prior).
RUNTIME_TREES = ("hcm", "baselines/prior", "baselines/perception")


def _files_sha256(folder: Path, names: tuple[str, ...]) -> dict[str, str]:
    return {n: file_sha256(folder / n) for n in names if (folder / n).is_file()}


def sequence_inputs(dataset: Path, obs: Path, name: str) -> dict[str, dict[str, str]]:
    """The sha256 of a sequence's ground truth (``gt``) and observations (``obs``) files."""
    return {"gt": _files_sha256(Path(dataset) / name, GT_FILES), "obs": _files_sha256(Path(obs) / name, OBS_FILES)}


def perception_stamp(dataset: Path, name: str, *, noise: dict[str, Any], seed: int) -> dict[str, Any]:
    """What a sequence's observations are made from: the sha256 of its ground truth, the noise preset's
    parameters, the seed, and one sha256 over the perception's code (every file of ``baselines/perception``
    and ``hcm``, which it loads to pose the bodies)."""
    return {"gt": _files_sha256(Path(dataset) / name, GT_FILES), "noise": noise, "seed": int(seed),
            "perception_code": _perception_code()}


def _tree_files(trees: tuple[str, ...]) -> list[str]:
    """Every file under these folders of the repository (relative paths), bytecode caches left out."""
    return sorted(p.relative_to(REPO).as_posix() for tree in trees for p in (REPO / tree).rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts)


@functools.lru_cache(maxsize=1)
def _perception_code() -> str:
    files = {r: file_sha256(REPO / r) for r in _tree_files(("baselines/perception", "hcm"))}
    return hashlib.sha256(json.dumps(files, sort_keys=True).encode()).hexdigest()


def dataset_identity(dataset: Path) -> dict[str, Any]:
    """The dataset's generator block of ``index.json``: the same for every sequence of one config."""
    index = load_json(Path(dataset) / "index.json")
    if not isinstance(index, dict) or not isinstance(index.get("generator"), dict):
        raise FormatError(Path(dataset) / "index.json", "generator", "the generator block hcm-generate writes",
                          "none")
    return index["generator"]


_FINGERPRINT = r"""
import importlib, importlib.metadata, json, sys
from pathlib import Path
root = Path(sys.argv[1]).resolve()
for m in json.loads(sys.argv[2]):
    importlib.import_module(m)
from baselines.runner import get_method
get_method(sys.argv[3])
files = set()
for mod in list(sys.modules.values()):
    f = getattr(mod, "__file__", None)
    if f and Path(f).is_absolute() and Path(f).is_file() and Path(f).resolve().is_relative_to(root):
        rel = Path(f).resolve().relative_to(root)
        if rel.parts[0] in json.loads(sys.argv[5]):  # the project's packages, not a venv inside the clone
            files.add(rel.as_posix())
versions = {}
for p in json.loads(sys.argv[4]):
    try:
        versions[p] = importlib.metadata.version(p)
    except importlib.metadata.PackageNotFoundError:
        versions[p] = None
print(json.dumps({"files": sorted(files), "packages": versions}))
"""


def code_fingerprint(method: str) -> dict[str, Any]:
    """What the figures of ``method`` depend on besides their inputs: per repository file loaded by a fresh
    interpreter that imports the method, the perception and the evaluator, its sha256 (and the prior's
    weights'), the packages' versions, and one sha256 over all of it."""
    out = subprocess.run([sys.executable, "-c", _FINGERPRINT, str(REPO), json.dumps(CODE_MODULES), method,
                          json.dumps(PACKAGES), json.dumps(PROJECT_PACKAGES)], capture_output=True, text=True, cwd=REPO, check=False)
    if out.returncode != 0:
        raise HCMInputError(f"{method}: its modules do not import: {out.stderr.strip().splitlines()[-1:]}")
    found = json.loads(out.stdout.strip().splitlines()[-1])
    # Methods import the body model, the prior's networks and their weights when they run, not when they
    # are imported: those trees count whole.
    rels = set(found["files"]) | set(_tree_files(RUNTIME_TREES))
    files = {r: file_sha256(REPO / r) for r in sorted(rels)}
    blob = json.dumps({"files": files, "packages": found["packages"]}, sort_keys=True).encode()
    return {"sha256": hashlib.sha256(blob).hexdigest(), "files": files, "packages": found["packages"]}


def method_key(method: str, options: dict[str, Any] | None, *, noise: str, seed: int) -> str:
    """The ledger's name for one method run: ``pace noise=paper seed=0 options=1a2b3c4d``."""
    opts = hashlib.sha256(json.dumps(options, sort_keys=True).encode()).hexdigest()[:8]
    return f"{method} noise={noise} seed={seed} options={opts}"


def commit() -> str:
    """``git describe``-like: the commit, ``+changes`` when the tree differs from it (informational)."""
    def git(*a: str) -> str:
        r = subprocess.run(["git", *a], capture_output=True, text=True, cwd=REPO, check=False)
        return r.stdout.strip() if r.returncode == 0 else ""

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    return head + ("+changes" if git("status", "--porcelain", "--untracked-files=no") else "")


@dataclass
class Ledger:
    """The records of one ledger file (``path``), or of this run only (``path=None``)."""

    path: Path | None
    dataset: dict[str, Any]
    data: dict[str, Any]
    #: read only (``--ledger-only``): what this run changes stays in memory, the file is never written
    read_only: bool = False

    @classmethod
    def open(cls, path: Path | None, dataset: Path, *, read_only: bool = False) -> "Ledger":
        """The ledger at ``path`` (created if absent, unless ``read_only``) for ``dataset``; one of another
        dataset config is refused (exit 2: name another file)."""
        ident = dataset_identity(dataset)
        ledger = cls(path, ident, {"format": LEDGER_FORMAT, "version": LEDGER_VERSION, "dataset": ident, "methods": {}},
                     read_only)
        if path is not None and Path(path).exists():
            ledger.data = ledger._read()
        return ledger

    def _read(self) -> dict[str, Any]:
        assert self.path is not None
        data = load_json(self.path)
        if not isinstance(data, dict) or data.get("format") != LEDGER_FORMAT:
            raise FormatError(self.path, "format", repr(LEDGER_FORMAT), repr(data.get("format") if isinstance(data, dict) else data))
        if data.get("version") != LEDGER_VERSION:
            raise FormatError(self.path, "version", str(LEDGER_VERSION), repr(data.get("version")))
        if data.get("dataset") != self.dataset:
            raise FormatError(self.path, "dataset", f"the generator block of this dataset's index.json "
                              f"({json.dumps(self.dataset, sort_keys=True)[:200]})",
                              "another dataset's (give this one its own --ledger file)")
        if not isinstance(data.get("methods"), dict):
            raise FormatError(self.path, "methods", "an object", type(data.get("methods")).__name__)
        return data

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """Read-modify-write under a lock, so two benchmarks writing one ledger lose nothing."""
        if self.path is None or self.read_only:
            yield
            return
        Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        with open(Path(self.path).with_name(f".{Path(self.path).name}.lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if Path(self.path).exists():
                self.data = self._read()
            yield
            write_json(self.path, self.data)

    def use(self, key: str, entry: dict[str, Any]) -> list[str]:
        """Make ``key`` the entry for this method run (its ``method``, ``options``, ``seed``, ``noise``
        and ``code``). Records made by other code no longer count: they move, whole, to the file's
        ``superseded`` list (the figures of that code stay reproducible from the commit they name).
        Returns the files that changed (empty when no record was superseded)."""
        with self._locked():
            old = self.data["methods"].get(key)
            changed: list[str] = []
            if old is not None and old.get("code", {}).get("sha256") != entry["code"]["sha256"] and old.get("sequences"):
                a, b = old.get("code", {}), entry["code"]
                changed = sorted(f for f in set(a.get("files", {})) | set(b["files"])
                                 if a.get("files", {}).get(f) != b["files"].get(f))
                changed += [f"{p} {a.get('packages', {}).get(p)} -> {v}" for p, v in b["packages"].items()
                            if a.get("packages", {}).get(p) != v]
                self.data.setdefault("superseded", []).append({"key": key, **old})
                old = None
            self.data["methods"][key] = {**entry, "sequences": {} if old is None else old.get("sequences", {})}
        return changed

    def record(self, key: str, name: str) -> dict[str, Any] | None:
        return self.data["methods"].get(key, {}).get("sequences", {}).get(name)

    def valid(self, key: str, name: str, inputs: dict[str, dict[str, str]]) -> bool:
        """Whether ``name`` has a record under ``key`` made from these inputs (a sequence not on this
        machine is never asked: its record stands on the dataset config alone)."""
        rec = self.record(key, name)
        return rec is not None and all(rec["inputs"].get(k) == v for k, v in inputs.items() if v)

    def put(self, key: str, name: str, record: dict[str, Any]) -> None:
        with self._locked():
            self.data["methods"][key].setdefault("sequences", {})[name] = record

    def names(self, key: str) -> list[str]:
        return sorted(self.data["methods"].get(key, {}).get("sequences", {}))


def score_rows(row_folders: dict[str, Path], dataset: Path, name: str) -> dict[str, dict[str, list[float]]]:
    """Each row's ``(sum, count)`` per metric for one sequence (``hcm-eval``'s scoring of that file)."""
    from evaluation.evaluate import evaluate

    out = {}
    for row, folder in row_folders.items():
        report = evaluate(folder, dataset, sequences=[name], n_bootstrap=1, strict=True)
        out[row] = {m: [s, n] for m, (s, n) in report.sequences[0].sums_counts().items()}
    return out


def run_scored(ledger: Ledger, method: str, options: Any, *, row_folders: dict[str, Path], names: list[str],
               dataset: Path, obs: Path, work: Path, noise: str, seed: int, workers: int,
               about: Callable[[str], dict[str, Any]] | None = None) -> str:
    """Run ``method`` on those of ``names`` (sequences of ``dataset`` perceived into ``obs``) the ledger has
    no valid record of, scoring each row (``row_folders``: row → folder of its predictions) into the
    ledger as each sequence finishes. Returns the method's ledger key."""
    from baselines.runner import get_method, jsonable, run_method

    m = get_method(method)
    opts_dict = jsonable(m.options_to_dict(options))
    code = code_fingerprint(method)
    key = method_key(method, opts_dict, noise=noise, seed=seed)
    before = ledger.data["methods"].get(key, {})
    changed = ledger.use(key, {"method": method, "options": opts_dict, "noise": noise, "seed": int(seed), "code": code})
    if changed:
        commits = sorted({r.get("commit", "?") for r in before.get("sequences", {}).values()})
        kept = ("not counted (the file is not written: --ledger-only)" if ledger.read_only else
                "not counted, and kept in the ledger's 'superseded' list")
        print(f"ledger {ledger.path}: {method}'s {len(before.get('sequences', {}))} records were made by other code "
              f"(at {', '.join(commits)}): {kept}; {len(changed)} files changed: {', '.join(changed[:6])}"
              f"{' …' if len(changed) > 6 else ''}")
    if not names:  # nothing of this machine's to run or score: the ledger's records as they are
        return key
    inputs = {n: sequence_inputs(dataset, obs, n) for n in names}
    for n in names:
        if ledger.record(key, n) is not None and not ledger.valid(key, n, inputs[n]):
            print(f"ledger {ledger.path}: {method} on {n}: its record was made from other inputs; running it again")
    todo = [n for n in names if not ledger.valid(key, n, inputs[n])]
    folder = work / method
    stamp, made_by = folder / ".ledger.json", {"key": key, "code": code["sha256"]}
    if folder.exists() and (not stamp.is_file() or load_json(stamp) != made_by):
        # Predictions of other options or code must not be scored as these: set aside, not deleted.
        tag = hashlib.sha256(stamp.read_bytes() if stamp.is_file() else b"").hexdigest()[:8]
        aside = work / f"{method}.other-{tag}"
        if aside.exists():
            shutil.rmtree(aside)
        folder.rename(aside)
        print(f"{folder}: made with other options or code; moved to {aside}")
    folder.mkdir(parents=True, exist_ok=True)
    write_json(stamp, made_by)

    def on_written(name: str) -> None:
        ledger.put(key, name, {"inputs": inputs[name], "rows": score_rows(row_folders, dataset, name),
                               "about": about(name) if about else {}, "commit": commit()})

    done_here = [n for n in todo if (folder / f"{n}.npz").is_file()]  # an interrupted run's finished ones
    for n in done_here:
        on_written(n)
    rest = [n for n in todo if n not in done_here]
    print(f"{method}: {len(names) - len(todo)} of {len(names)} sequences from the ledger, {len(done_here)} scored "
          f"from {folder}, {len(rest)} to run")
    if rest:
        run_method(m, obs, folder, options=options, seed=seed, progress=True, workers=workers, sequences=rest,
                   force=True, on_written=on_written)
    return key


def pooled(ledger: Ledger, key: str, row: str, names: list[str]) -> dict[str, float | None]:
    """``row``'s pooled figures over those of ``names`` the ledger holds under ``key``."""
    from evaluation.evaluate import pooled_from_sums

    recs = [ledger.record(key, n) for n in names]
    return pooled_from_sums({m: (s, c) for m, (s, c) in r["rows"][row].items()} for r in recs if r is not None)
