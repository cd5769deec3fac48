"""The tutorials' shell commands run as written: each ``sh`` block of a page, in the
page's order, from an empty folder, as a user pastes them (a ``text`` block is a form
for the user's own files and is not run)."""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
BLOCK = re.compile(r"^ *```sh\n(.*?)^ *```", re.S | re.M)
#: the pages whose commands run here, top to bottom
PAGES = ["docs/tutorials/score-a-log.md"]

pytestmark = pytest.mark.slow


def commands(page: str) -> list[list[str]]:
    """Each command line of the page's ``sh`` blocks, split as the shell splits it."""
    lines = [ln.strip() for b in BLOCK.findall((ROOT / page).read_text()) for ln in b.splitlines()]
    return [shlex.split(ln) for ln in lines if ln and not ln.startswith("#")]


def test_the_score_tutorial_has_its_steps():
    steps = [c[:2] for c in commands("docs/tutorials/score-a-log.md")]
    assert steps == [["twin", "bench"], ["twin", "score"], ["twin", "compare"], ["twin", "score"]]


@pytest.mark.parametrize("page", PAGES)
def test_the_tutorial_runs_as_written(tmp_path, page):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    twin = [sys.executable, "-m", "twin"]  # the `twin` of this environment
    out = []
    for cmd in commands(page):
        assert cmd[0] == "twin", cmd
        done = subprocess.run([*twin, *cmd[1:]], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=900)  # fmt: skip
        assert done.returncode == 0, f"{shlex.join(cmd)}: {done.stderr[-1500:]}"
        out.append(done.stdout)
    if page.endswith("score-a-log.md"):
        # the run's own ir-pnp, scored as a log: the same figures, in its row
        compare = next(o for o in out if o.startswith("# 2 runs"))
        tre = next(r for r in compare.splitlines() if r.startswith("| ir-pnp | TRE |"))
        cells = [c.strip() for c in tre.strip("|").split("|")]
        assert cells[2] == cells[3] and cells[4] in ("+0.000 (no)",), cells
        runs = tmp_path / "runs"
        own = json.loads((runs / "gt" / "results.json").read_text())["trackers"]["ir-pnp"]
        log = json.loads((runs / "gt-log" / "results.json").read_text())["trackers"]["external"]
        mean = ("static", "overall", "tre", "norm", "mean")

        def at(r, path):
            for k in path:
                r = r[k]
            return r

        assert at(log, mean) == pytest.approx(at(own, mean), rel=1e-6)
        report = (runs / "gt-log" / "report.md").read_text()
        assert report.startswith("# Scored log: runs/gt/trajectories/ir-pnp_est.tum")
        assert "wall time" not in report and str(tmp_path) not in report
        on_c1 = json.loads((runs / "gt-C1" / "run.json").read_text())
        assert on_c1["score"]["aligned_on"] == "C1" and on_c1["score"]["aligned_frames"] == 20
        assert not any(u.endswith("/C1") for u in on_c1["completed_units"])
