"""The robustness suite: every malformed input in ``tests/robustness/<kind>/``
run through the command line as a user would give it (README.md beside)."""

from __future__ import annotations

import csv
import hashlib
import importlib
import json
import shutil
import tomllib
from pathlib import Path

import pytest

from twin.cli import main

ROOT = Path(__file__).parent
CASES = [
    (folder.name, case)
    for folder in sorted(p for p in ROOT.iterdir() if (p / "cases.toml").is_file())
    for case in tomllib.loads((folder / "cases.toml").read_text())["case"]
]


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _run_folder(small_run: Path, case: dict, data: Path, dest: Path) -> Path:
    """A copy of the prepared run with the case's damage done to it."""
    shutil.copytree(small_run, dest)
    if "interrupt_after" in case:  # stopped after its first units, as Ctrl-C leaves it
        meta = json.loads((dest / "run.json").read_text())
        meta.update(
            status="interrupted", completed_units=meta["completed_units"][: case["interrupt_after"]]
        )
        (dest / "run.json").write_text(json.dumps(meta))
    if "cut_unit" in case:  # a unit recorded as done, its last rows lost (a cut mid-rewrite)
        meta = json.loads((dest / "run.json").read_text())
        unit = meta["completed_units"][case["cut_unit"]]
        with open(dest / "frames.csv", newline="") as f:
            table = list(csv.reader(f))
        t, p, c = (table[0].index(k) for k in ("tracker", "phase", "config"))
        unit_of = lambda r: f"{r[t]}/{r[p]}" + ("" if r[p] == "dynamic" else f"/{r[c]}")  # noqa: E731
        mine = [i for i, r in enumerate(table[1:], 1) if unit_of(r) == unit]
        drop = set(mine[len(mine) // 2 :])
        with open(dest / "frames.csv", "w", newline="") as f:
            csv.writer(f).writerows(r for i, r in enumerate(table) if i not in drop)
        meta["status"] = "interrupted"
        (dest / "run.json").write_text(json.dumps(meta))
    for name, kind in case.get("symlink", {}).items():  # the name, a link out of the run
        outside = dest.parent / "outside" / name
        outside.parent.mkdir(parents=True, exist_ok=True)
        if kind == "dir":
            outside.mkdir()
            (outside / "kept.png").write_bytes(b"not a figure of this run")
        else:
            outside.write_text("a file outside the run")
        target = dest / name
        shutil.rmtree(target) if target.is_dir() else target.unlink(missing_ok=True)
        target.symlink_to(outside, target_is_directory=kind == "dir")
    for name, changes in case.get("json_set", {}).items():  # keys of a JSON file set or dropped
        table = json.loads((dest / name).read_text())
        table.update(changes)
        for key in case.get("json_drop", {}).get(name, []):
            table.pop(key)
        (dest / name).write_text(json.dumps(table))
    for name, source in case.get("replace", {}).items():
        shutil.copyfile(data / source, dest / name)
    for name in case.get("remove", []):
        target = dest / name
        shutil.rmtree(target) if target.is_dir() else target.unlink()
    for name, keep in case.get("truncate", {}).items():
        (dest / name).write_bytes((dest / name).read_bytes()[:keep])
    for name, rows in case.get("keep_rows", {}).items():  # the header and ``rows`` rows
        lines = (dest / name).read_text().splitlines(keepends=True)
        (dest / name).write_text("".join(lines[: 1 + rows]))
    for name, rows in case.get("truncate_row", {}).items():  # row ``rows + 1`` cut in its fields
        lines = (dest / name).read_text().splitlines(keepends=True)
        (dest / name).write_text("".join(lines[: 1 + rows]) + lines[1 + rows][:12])
    for name, (row, column, value) in case.get("edit_cell", {}).items():
        with open(dest / name, newline="") as f:
            table = list(csv.reader(f))
        table[row][table[0].index(column)] = value
        with open(dest / name, "w", newline="") as f:
            csv.writer(f).writerows(table)
    return dest


@pytest.mark.parametrize("kind, case", CASES, ids=[f"{k}/{c['id']}" for k, c in CASES])
def test_case(kind, case, tmp_path, capsys, request, monkeypatch):
    data = ROOT / kind
    monkeypatch.chdir(tmp_path)
    if "call" in case:  # a file kind no command reads yet: its reader, as the library gives it
        module, name = case["call"].split(":")
        reader = getattr(importlib.import_module(module), name)
        with pytest.raises(ValueError) as e:
            reader(data / case["file"])
        assert case["error"] in str(e.value) and "\n" not in str(e.value)
        assert case.get("not_in_error", "\0") not in str(e.value)
        return
    values = {"dir": str(data), "out": str(tmp_path / "out"), "tmp": str(tmp_path)}
    if "file" in case:
        values["file"] = str(data / case["file"])
    run = None
    if any("{run" in a for a in case["argv"]):
        small_run = request.getfixturevalue("small_run")
        capsys.readouterr()  # the prepared run's own progress lines
        run = _run_folder(small_run, case, data, tmp_path / "run")
        values["run"] = str(run)
        values["run2"] = str(shutil.copytree(small_run, tmp_path / "run2"))
    before = _digest(run) if run else {}
    outside = tmp_path / "outside"
    kept = _digest(outside) if outside.is_dir() else {}
    argv = [a.format(**values) for a in case["argv"]]
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own usage errors
        code = e.code
    err = capsys.readouterr().err
    assert code == case.get("exit", 2), err
    assert "Traceback" not in err
    if case.get("exit", 2) == 2 and not case.get("usage"):
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"twin {argv[0]}: error: "), err
    assert case["error"] in err, err
    if "not_in_error" in case:  # what an input file holds is never quoted back
        assert case["not_in_error"] not in err, err
    if case.get("same_rows"):  # a resumed run holds every frame once, as the whole run did

        def rows(folder):
            with open(folder / "frames.csv", newline="") as f:
                return sorted(tuple(r[:4]) for r in csv.reader(f))

        assert rows(run) == rows(request.getfixturevalue("small_run"))
    if kept:  # nothing was written through a symlink out of the run
        assert _digest(outside) == kept, "a write followed a symlink out of the run folder"
    if not case.get("writes"):
        assert not (tmp_path / "out").exists(), "an input error wrote its --out"
        if run is not None:
            assert _digest(run) == before, "an input error changed the run folder"
