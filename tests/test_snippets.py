"""Every Python snippet in the README and the docs runs as a user runs it: saved to
a file and started with ``python`` from an empty folder (the twin's pool spawns its
workers, which import that file again). A snippet that is an excerpt (a patch of
another project, a plugin module) is named here as one, so a new snippet must be
classified; and the same call at a script's top level, unguarded, is refused in one
line that names the guard, before anything is written."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
#: file -> the snippets (by their index in the file) that run as scripts
RUN = {
    "README.md": [0],
    "docs/api.md": [0, 1, 2],
    "docs/tutorials/first-run.md": [0],
}
#: file -> snippets that are excerpts, and why
EXCERPTS = {
    "docs/formats.md": {0: "lines to add to bop_toolkit's dataset_params.py"},
    "docs/tutorials/your-tracker.md": {0: "the plugin module, run by tests/test_example_plugin.py"},
}
SNIPPET = re.compile(r"```python\n(.*?)```", re.S)


def snippets(path: str) -> list[str]:
    return SNIPPET.findall((ROOT / path).read_text())


def test_every_snippet_is_run_or_named_as_an_excerpt():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for page in pages:
        rel = page.relative_to(ROOT).as_posix()
        found = len(snippets(rel))
        listed = len(RUN.get(rel, [])) + len(EXCERPTS.get(rel, {}))
        assert found == listed, f"{rel}: {found} Python snippets, {listed} listed here"


def run_script(folder: Path, text: str) -> subprocess.CompletedProcess:
    script = folder / "snippet.py"
    script.write_text(text)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, str(script)], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("path,index", [(p, i) for p, ids in RUN.items() for i in ids])
def test_the_snippet_runs_from_a_file(tmp_path, path, index):
    done = run_script(tmp_path, snippets(path)[index])
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr


def test_an_unguarded_script_is_refused_in_one_line_naming_the_guard(tmp_path):
    """The README's call without its guard: refused before the run folder exists."""
    done = run_script(tmp_path, "import twin.api\n\n"
                      'twin.api.bench("quick", out="runs/quick", trackers=["ir-pnp"], '
                      "workers=2)\n")  # fmt: skip
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("twin.bench.executors.MainNotGuarded: snippet.py, line 3: ")
    assert 'put it under `if __name__ == "__main__":`' in last
    assert not (tmp_path / "runs").exists()


def test_a_script_read_from_standard_input_is_refused_in_one_line(tmp_path):
    """``python - < FILE``: the workers cannot import the script again; refused before
    the run folder exists, naming the fix (a worker dying four times named nothing)."""
    script = 'import twin.api\n\nif __name__ == "__main__":\n    twin.api.bench("quick", ' \
        'out="runs/quick", trackers=["ir-pnp"], workers=2)\n'  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-"], input=script, cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("twin.bench.executors.MainNotGuarded: a script read as <stdin>")
    assert "run it from its file (python FILE), or pass workers=1" in last
    assert not (tmp_path / "runs").exists()


def test_a_guarded_call_and_an_interactive_one_are_not_refused(tmp_path):
    """Where a call sits decides: at the top level of a script (refused), under the
    guard, in ``python -c`` and under pytest (a package's ``__main__``, which
    multiprocessing does not run again)."""
    from twin.bench.executors import unguarded_call

    assert unguarded_call() is None
    code = "from twin.bench.executors import unguarded_call\n"
    probe = tmp_path / "probe.py"
    probe.write_text(code + "print(unguarded_call())\n"
                     "if __name__ == '__main__':\n    print(unguarded_call())\n")  # fmt: skip
    out = subprocess.run([sys.executable, str(probe)], capture_output=True, text=True,
                         check=True).stdout.split("\n")  # fmt: skip
    assert out[0] == repr((str(probe), 2))  # the top level: line 2
    assert out[1] == "None"  # under the guard
    inline = subprocess.run([sys.executable, "-c", code + "print(unguarded_call())"],
                            capture_output=True, text=True, check=True).stdout  # fmt: skip
    assert inline.strip() == "None"
