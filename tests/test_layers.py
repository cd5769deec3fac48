"""The layer table of docs/ARCHITECTURE.md, checked against every import of
every module (an ast walk, imports inside functions included)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("twin",)
STDLIB = set(sys.stdlib_module_names)
#: Open to every layer, as the doc says.
EVERYWHERE = {"numpy", "scipy"}


def layer_table() -> list[dict]:
    """The rows of the architecture doc's layer table."""
    rows = []
    for line in (ROOT / "docs" / "ARCHITECTURE.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and re.fullmatch(r"L\d", cells[0]):
            folder = cells[1].strip("`")
            rows.append(
                {
                    "layer": int(cells[0][1]),
                    "folder": folder,
                    "project": cells[3],
                    "third_party": {t.strip() for t in cells[4].split(",")},
                }
            )
    return rows


ROWS = layer_table()


def folder_of(module: str) -> dict | None:
    """The table row a module (dotted name) belongs to: the deepest folder that holds it."""
    parts = tuple(module.split("."))
    best = None
    for row in ROWS:
        folder = row["folder"]
        prefix = ("twin",) if folder == "twin/*.py" else tuple(folder.rstrip("/").split("/"))
        if parts[: len(prefix)] == prefix and (best is None or len(prefix) > best[0]):
            best = (len(prefix), row)
    return best[1] if best else None


def modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append((".".join(parts), path))
    return out


def imports(path: Path) -> list[tuple[str, bool]]:
    """(imported module, at module level?) for every import in the file."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    top |= {id(n) for node in tree.body if isinstance(node, ast.If | ast.Try) for n in node.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, id(node) in top))
    return out


def allowed(src: dict, dst: dict, top_level: bool) -> bool:
    if src is dst or src["project"] == "all":
        return True
    if src["project"] == "none":
        return False
    rule = src["project"]
    if dst["layer"] == 0 and "L0" in rule:
        return True
    if dst["layer"] == 1 and "L1" in rule:
        inside_only = re.search(r"`([\w/]+)/` inside functions only", rule)
        return not (inside_only and dst["folder"].rstrip("/") == inside_only[1] and top_level)
    return dst["layer"] >= 2 and f"L{dst['layer']}" in rule


def test_the_table_covers_every_module():
    assert {r["folder"] for r in ROWS} >= {
        "twin/metrics/",
        "twin/*.py",
        "twin/sim/",
        "twin/trackers/",
    }
    orphans = [m for m, _ in modules() if folder_of(m) is None]
    assert not orphans


@pytest.mark.parametrize("module, path", modules(), ids=lambda v: v if isinstance(v, str) else "")
def test_imports_follow_the_layer_table(module, path):
    src = folder_of(module)
    bad = []
    for name, top_level in imports(path):
        root = name.split(".")[0]
        if root in PACKAGES:
            dst = folder_of(name) or folder_of(name.rsplit(".", 1)[0])
            if dst is None or not allowed(src, dst, top_level):
                bad.append(f"{name} ({dst['folder'] if dst else '?'})")
        elif root not in STDLIB | EVERYWHERE and "all" not in src["third_party"]:
            if root not in src["third_party"]:
                bad.append(f"{name} (third-party)")
    assert not bad, f"{module} ({src['folder']}, L{src['layer']}) imports {bad}"


def test_the_checker_catches_a_violation(tmp_path):
    """A tracker importing the twin's rig, or the core importing OpenCV, is caught."""
    trackers_row = folder_of("twin.trackers.ir_pnp")
    core = folder_of("twin.interfaces")
    assert not allowed(trackers_row, folder_of("twin.sim.rig"), True)
    assert not allowed(core, folder_of("twin.bench.runner"), False)
    assert "cv2" not in core["third_party"]
    bench = folder_of("twin.bench.runner")
    assert allowed(bench, folder_of("twin.hardware.realsense"), False)
    assert not allowed(bench, folder_of("twin.hardware.realsense"), True)


def run_fresh(code: str, env_drop: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    import os

    env = {k: v for k, v in os.environ.items() if k not in env_drop}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=120
    )


def test_core_interfaces_load_neither_mujoco_nor_opencv():
    core = [m for m, _ in modules() if folder_of(m)["layer"] == 0]
    code = (
        "import importlib, sys\n"
        f"for m in {core!r}: importlib.import_module(m)\n"
        "print(sorted(m for m in ('mujoco', 'cv2', 'trimesh', 'matplotlib') if m in sys.modules))"
    )
    out = run_fresh(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_command_line_builds_its_parser_without_the_renderer_or_the_fit():
    """Every ``twin`` command builds the whole parser first: MuJoCo and the fit's
    optimisers (scipy.optimize, scipy.stats: ~1.7 s) load only in the command that
    uses them."""
    code = (
        "import sys\n"
        "from twin.cli import build_parser\n"
        "build_parser()\n"
        "print(sorted(m for m in ('mujoco', 'scipy.optimize', 'scipy.stats') if m in sys.modules))"
    )
    out = run_fresh(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_sim_camera_imported_first_renders_headless_without_mujoco_gl():
    """Importing the sim camera first, in a fresh interpreter with no MUJOCO_GL and no
    display, picks EGL before MuJoCo loads, and a frame renders."""
    code = (
        "from twin.sim.camera import SimCamera\n"
        "import os\n"
        "print(os.environ.get('MUJOCO_GL'))\n"
        "from twin.sim.rig import SimRig\n"
        "from twin.tools import get_tool\n"
        "rig = SimRig(get_tool('active'))\n"
        "with SimCamera(rig, ('ir1',)) as cam:\n"
        "    print(cam.read().image('ir1').max())\n"
    )
    out = run_fresh(code, env_drop=("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM"))
    assert out.returncode == 0, out.stderr
    gl, brightest = out.stdout.split()
    assert gl == "egl"
    assert int(brightest) == 255  # the lit LEDs saturate


#: What runs a plan: it takes objects (the plan, a tool, a camera specification),
#: never a scenario to plan again or a name to look up again.
RUNS_A_PLAN = ("twin/bench/runner.py", "twin/bench/capture.py", "twin/bench/dispatch.py",
               "twin/sim/", "twin/hardware/")  # fmt: skip
#: Parameters that would carry a registry's name.
NAME_PARAMETERS = {"tool", "camera", "tool_name", "camera_name", "camera_spec", "spec"}


def name_parameters(path: Path, root: Path = ROOT) -> list[str]:
    """Each parameter of ``path``'s functions annotated as a bench scenario, or named
    for a tool or camera and annotated as a string."""
    tree = ast.parse(path.read_text())
    bad = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        a = node.args
        for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs]:
            note = ast.unparse(arg.annotation) if arg.annotation is not None else ""
            named = arg.arg in NAME_PARAMETERS and note.replace(" ", "") in ("str", "str|None")
            if "BenchScenario" in note or named:
                bad.append(f"{path.relative_to(root)}:{node.lineno} {node.name}({arg.arg}: {note})")
    return bad


def test_what_runs_a_plan_takes_objects_not_scenarios_or_names():
    """No parameter of the runner, the twin's backend or the hardware backend is a
    BenchScenario or a tool or camera name: ``twin.bench.plan.resolve`` binds them once
    (there were 29 BenchScenario parameters there)."""
    paths = []
    for place in RUNS_A_PLAN:
        target = ROOT / place
        paths += sorted(target.rglob("*.py")) if place.endswith("/") else [target]
    assert len(paths) > 20
    bad = [b for p in paths for b in name_parameters(p)]
    assert not bad, bad


def test_the_name_check_catches_a_scenario_and_a_tool_name(tmp_path):
    code = tmp_path / "m.py"
    code.write_text("def f(s: BenchScenario, tool: str, n: int, camera: str | None = None): ...\n")
    found = [b.split(" ", 1)[1] for b in name_parameters(code, tmp_path)]
    assert found == ["f(s: BenchScenario)", "f(tool: str)", "f(camera: str | None)"]


def import_graph() -> dict[str, set[str]]:
    """Module -> the project's modules it imports (a ``from pkg import mod`` counts
    the module), imports inside functions included."""
    known = {m for m, _ in modules()}
    graph: dict[str, set[str]] = {}
    for module, path in modules():
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name in known}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in known:
                subs = {f"{node.module}.{a.name}" for a in node.names} & known
                out |= subs or {node.module}
        graph[module] = out - {module}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_module_imports_in_a_circle():
    """No two of the project's modules import each other, even through others or
    inside a function: a circle is one idea split across files."""
    assert circles(import_graph()) == []


def test_the_circle_check_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(graph) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []
