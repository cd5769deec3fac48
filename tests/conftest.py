"""Shared fixtures: headless rendering and one rig per tool."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from twin.tools import get_tool


@pytest.fixture(scope="session")
def rigs():
    """One SimRig per tool, default camera modes (built lazily)."""
    from twin.sim.rig import SimRig

    cache = {}

    def get(tool: str = "active"):
        if tool not in cache:
            cache[tool] = SimRig(get_tool(tool))
        return cache[tool]

    return get


#: How many results.json files the session checked against the schema.
VALIDATED: list[str] = []


def check_metrics_csv(run_dir, results: dict) -> None:
    """metrics.csv holds results.json's every cell: each row's value is the number at
    its path (a summary's mean, or its sd or rms), and every tracker's static
    overall TRE is a row."""
    import csv
    import math

    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        t = results["trackers"][row["tracker"]][row["phase"]]
        config = row["configuration"]
        node = t if config == "" else t["overall"] if config == "overall" else (
            t["configurations"][config])  # fmt: skip
        for part in row["metric"].split("."):
            node = node[part]
        if isinstance(node, dict):
            node = node["mean"]
        if node is None or (isinstance(node, float) and not math.isfinite(node)):
            assert row["value"] == "", row
        else:
            assert float(row["value"]) == float(node), row
    for name, t in results["trackers"].items():
        if "static" in t and t["static"]["overall"].get("tre"):
            assert any(r["tracker"] == name and r["configuration"] == "overall"
                       and r["metric"] == "tre.norm" for r in rows), name  # fmt: skip


def check_errors_csv(run_dir, results: dict) -> None:
    """errors.csv's per-frame errors give results.json's figures back: the mean of each
    static configuration's TRE norms and TOE angles, to float rounding."""
    import csv
    import math

    with open(run_dir / "errors.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for name, t in results["trackers"].items():
        for config, d in (t.get("static") or {}).get("configurations", {}).items():
            mine = [r for r in rows if r["tracker"] == name and r["phase"] == "static"
                    and r["config"] == config and r["tre"] != ""]  # fmt: skip
            for column, path in (("tre", ("tre", "norm")), ("toe", ("toe", "angle"))):
                want = d[path[0]][path[1]]["mean"]
                if want is None or not mine:
                    assert want is None and not mine, (name, config, column)
                    continue
                got = sum(float(r[column]) for r in mine) / len(mine)
                assert math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-12), (name, config, column)


@pytest.fixture(scope="session", autouse=True)
def every_results_json_matches_the_schema():
    """Every results.json that ``analyse`` writes in this session (the CLI's, the API's,
    a study's units) is checked against the shipped JSON Schema as it is written,
    and its metrics.csv against it: a run whose files break either fails its test."""
    import json
    from pathlib import Path

    import jsonschema

    import twin.report.analysis as analysis
    from twin.results import schema

    validator = jsonschema.Draft202012Validator(schema())
    original = analysis.analyse

    def analyse_and_check(run_dir, *args, **kwargs):
        out = original(run_dir, *args, **kwargs)
        path = Path(run_dir) / "results.json"
        error = jsonschema.exceptions.best_match(
            validator.iter_errors(json.loads(path.read_text()))
        )
        assert error is None, f"{path}: {error.json_path}: {error.message}"
        check_metrics_csv(Path(run_dir), json.loads(path.read_text()))
        check_errors_csv(Path(run_dir), json.loads(path.read_text()))
        VALIDATED.append(str(path))
        return out

    analysis.analyse = analyse_and_check
    yield
    analysis.analyse = original
