"""Trackers from other packages: the example plugin under ``examples/`` installs
into a fresh virtual environment and is benchmarked by ``twin bench``, with no
file of the project edited."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from small_bench import derived_toml
from venvs import venv_beside_this_one

from twin.bench.plan import resolve, select_trackers
from twin.config import ConfigError
from twin.trackers.base import REGISTRY, TrackerBase, register
from twin.trackers.plugins import PLUGIN_ERRORS, plugin_problems

ROOT = Path(__file__).parents[2]
PLUGIN = ROOT / "examples" / "ir-epnp-plugin"


@pytest.mark.slow
def test_the_example_plugin_installs_into_a_fresh_venv_and_is_benchmarked(tmp_path):
    assert "ir-epnp" not in REGISTRY  # this environment has no plugin: the venv must bring it
    # the venv sees this environment's packages (the project and its dependencies,
    # nothing installed from the network) and gets the plugin of its own
    python = str(venv_beside_this_one(tmp_path / "venv"))
    pip = subprocess.run([python, "-m", "pip", "install", "-q", "--no-deps", str(PLUGIN)],
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert pip.returncode == 0, pip.stderr[-2000:]
    listed = subprocess.run([python, "-m", "twin.cli", "trackers", "--json"],
                            capture_output=True, text=True, timeout=120)  # fmt: skip
    names = {t["name"] for t in json.loads(listed.stdout)}
    assert "ir-epnp" in names and "ir-pnp" in names
    out = tmp_path / "run"
    run = subprocess.run(  # the tutorial's command
        [python, "-m", "twin.cli", "-q", "bench", "--quick", "--trackers", "ir-epnp,ir-pnp",
         "--out", str(out), "--workers", "1"],
        capture_output=True, text=True, timeout=900, cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    static = results["trackers"]["ir-epnp"]["static"]["overall"]
    assert static["frames"] == 100  # quick-v1: 5 configurations x 20 frames
    # EPnP on four LEDs is poorly conditioned: it finds the tool in part of the
    # frames, to millimetres (ir-pnp's SQPnP and refinement: every frame, ~0.3 mm)
    assert 0.2 < static["detection_rate"] < 1.0
    assert 1e-3 < static["tre"]["norm"]["mean"] < 0.05
    meta = json.loads((out / "run.json").read_text())
    assert list(meta["trackers"]) == ["ir-epnp", "ir-pnp"]
    assert meta["trackers"]["ir-epnp"]["tool"] == "active"
    # the tutorial's figures are this run's, as it prints them: they cannot drift
    tutorial = " ".join((ROOT / "docs" / "tutorials" / "your-tracker.md").read_text().split())
    pnp = results["trackers"]["ir-pnp"]["static"]["overall"]
    measured = (
        f"within 3 px in {static['detected']} of 100 static frames and put the tip "
        f"{static['tre']['norm']['mean'] * 1e3:.1f} mm from the truth on average"
    )
    assert measured in tutorial, f"docs/tutorials/your-tracker.md should say: {measured}"
    assert pnp["detection_rate"] == 1.0
    measured = f"found every frame at {pnp['tre']['norm']['mean'] * 1e3:.2f} mm"
    assert measured in tutorial, f"docs/tutorials/your-tracker.md should say: {measured}"
    # the plugin's tool, a model folder whose tool.xml includes the shipped ../common.xml:
    # the shipped ir-pnp runs on it from a scenario, its LEDs where its tool.toml says
    scenario = tmp_path / "tall.toml"
    scenario.write_text(
        derived_toml(
            "quick-tall",
            "quick-v1",
            "quick-v1 with ir-pnp on the plugin tool",
            trackers=[{"name": "ir-pnp", "tool": "active-tall"}],
        )
    )
    tall = tmp_path / "tall"
    run = subprocess.run(
        [python, "-m", "twin.cli", "-q", "bench", "--scenario", str(scenario), "--trackers",
         "ir-pnp", "--out", str(tall), "--workers", "1"],
        capture_output=True, text=True, timeout=900, cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    results = json.loads((tall / "results.json").read_text())["trackers"]["ir-pnp"]
    assert results["tool"] == "active-tall"
    static = results["static"]["overall"]  # 0.8 and 0.19 mm; the shipped tool: 1.0, 0.26 mm
    assert static["detection_rate"] >= 0.6 and static["tre"]["norm"]["mean"] < 1e-3
    measured = (f"finds it in {static['detected']} of 100 static frames of quick-v1, at a "
                f"{static['tre']['norm']['mean'] * 1e3:.2f} mm TRE")  # fmt: skip
    assert measured in tutorial, f"docs/tutorials/your-tracker.md should say: {measured}"


def test_trackers_adds_a_registered_tracker_the_scenario_does_not_list():
    quick = resolve("quick").scenario
    assert "ir-stereo" in [r.name for r in quick.trackers]
    exact = resolve("exact").scenario
    picked = select_trackers(exact, ["ir-pnp", "ir-stereo"])
    assert [r.name for r in picked.trackers] == ["ir-pnp", "ir-stereo"]
    # the scenario's own entry keeps its settings (exact-v1: rgbd-spheres adds the radius)
    own = select_trackers(exact, ["rgbd-spheres"]).trackers[0]
    assert own.settings == {"add_radius": True} and own.tool == "passive"
    with pytest.raises(ConfigError, match="not a tracker of exact-v1 .* nor a registered one"):
        select_trackers(exact, ["ir-magic"])
    with pytest.raises(ConfigError, match="twin score LOG --run"):  # a log is scored, not run
        select_trackers(exact, ["pose-log"])
    with pytest.raises(ConfigError, match="distinct"):
        select_trackers(exact, ["ir-pnp", "ir-pnp"])


def test_a_name_taken_is_refused_and_a_broken_plugin_is_named():
    with pytest.raises(ValueError, match="'ir-pnp' is taken by twin.trackers.ir_pnp.IrPnpTracker"):

        @register("ir-pnp", object, tool="active", streams=("ir1",), description="x")
        class Impostor(TrackerBase):
            def _track(self, frames):  # pragma: no cover
                raise AssertionError

    PLUGIN_ERRORS["broken"] = "broken_pkg: ImportError: no module named cv3"
    try:
        assert "broken (broken_pkg: ImportError" in plugin_problems()
        with pytest.raises(ConfigError, match="plugins that failed to load: broken"):
            select_trackers(resolve("quick").scenario, ["ir-magic"])
    finally:
        del PLUGIN_ERRORS["broken"]
    assert sys.modules["twin.trackers.plugins"].plugin_problems() == ""


def test_a_tool_plugins_folders_join_the_registry_and_a_taken_name_is_named(tmp_path, monkeypatch):
    """A package declared in ``tracking_twin.tools`` holds tool folders: each joins the
    registry (its tool.xml including the shipped ../common.xml compiles); one whose
    name is taken is left out and named where an unknown tool is asked for."""
    from importlib.metadata import EntryPoint

    import twin.tools as tools
    from twin.sim.tool_mesh import model_mesh

    package = tmp_path / "my_tools"
    for folder, name in (("probe", "my-probe"), ("clash", "active")):
        (package / folder).mkdir(parents=True)
        toml = (ROOT / "models" / "tools" / "active" / "tool.toml").read_text()
        (package / folder / "tool.toml").write_text(toml.replace('"active"', f'"{name}"'))
        xml = (ROOT / "models" / "tools" / "active" / "tool.xml").read_text()
        (package / folder / "tool.xml").write_text(xml)
    (package / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = EntryPoint(name="my-tools", value="my_tools", group=tools.TOOL_GROUP)
    monkeypatch.setattr(
        tools, "entry_points", lambda group: [ep] if group == tools.TOOL_GROUP else []
    )
    monkeypatch.setattr(tools, "TOOL_PLUGIN_ERRORS", {})
    tools.registry.cache_clear()
    try:
        reg = tools.registry()
        assert reg["my-probe"].folder == package / "probe"
        assert reg["active"].folder == ROOT / "models" / "tools" / "active"  # the shipped one
        assert len(model_mesh(reg["my-probe"]).vertices) == len(model_mesh(reg["active"]).vertices)
        with pytest.raises(ValueError, match="tool plugins that failed to load: my-tools .*"
                           "the name 'active' is taken"):  # fmt: skip
            tools.get_tool("nosuch")
    finally:
        tools.registry.cache_clear()


def _plugin_distribution(folder: Path, name: str, module: str, code: str, group: str) -> dict:
    """A distribution on ``folder`` (its dist-info and module) whose entry point in
    ``group`` names ``module``; the environment that puts it on the path."""
    import os

    info = folder / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n{name} = {module}\n")
    (folder / f"{module}.py").write_text(code)
    return {**os.environ, "PYTHONPATH": f"{folder}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}


@pytest.mark.parametrize("group", ["tracking_twin.trackers", "tracking_twin.tools"])
def test_a_plugin_that_exits_at_import_is_named_and_the_command_runs(tmp_path, group):
    """A plugin module that calls sys.exit() at import (an argument parser run at import
    time does) made `twin trackers`, `twin scenarios`, `twin bench` and `twin score`
    exit 0 having done and printed nothing. It is named as a plugin that failed, and
    the command does its job."""
    env = _plugin_distribution(tmp_path, "exiting", "exits_at_import",
                               "import sys\nsys.exit(0)\n", group)  # fmt: skip
    command = (
        ["trackers"]
        if group.endswith("trackers")
        else ["bench", "--quick", "--trackers", "ir-nonesuch", "--out", "o"]
    )
    done = subprocess.run([sys.executable, "-m", "twin.cli", *command], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    if group.endswith("trackers"):
        assert done.returncode == 0, done.stderr
        assert "ir-pnp:" in done.stdout  # the list was printed
        assert "exiting (exits_at_import: exited at import (SystemExit 0))" in done.stdout
    else:  # the tool registry names it where a tool is asked for; the command refuses
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert "--trackers 'ir-nonesuch'" in done.stderr  # it got as far as the trackers


def test_a_plugin_written_for_the_old_import_paths_is_named_with_the_new(tmp_path):
    """0.2.0 moved the trackers under twin/: a plugin importing `trackers.base` is named
    with the package to import instead."""
    env = _plugin_distribution(tmp_path, "oldpath", "old_plugin",
                               "from trackers.base import register\n",
                               "tracking_twin.trackers")  # fmt: skip
    done = subprocess.run([sys.executable, "-m", "twin.cli", "trackers"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert ("oldpath (old_plugin: imports 'trackers', which is 'twin.trackers' since "
            "tracking-twin 0.2.0") in done.stdout  # fmt: skip
