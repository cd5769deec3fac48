"""results.json against its shipped JSON Schema: a real run validates, and the
schema refuses what a reader would misread (a NaN without its reason, a tracker
without its fields, a rate above 1)."""

import copy
import json

import jsonschema
import pytest
from small_bench import bench_toml

from twin.cli import main
from twin.results import schema

SCENARIO = bench_toml("schema-small", seed=3, frames=3, configurations=("C1", "C4"), duration=1.5)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("schema")
    (root / "s.toml").write_text(SCENARIO)
    assert main(["bench", "--scenario", str(root / "s.toml"), "--out", str(root / "run")]) == 0
    return json.loads((root / "run" / "results.json").read_text())


def innermost(errors):
    """The errors beneath a oneOf's summary ("is not valid under any of ...")."""
    for e in errors:
        yield from innermost(e.context) if e.context else [e]


def problems(document) -> list[str]:
    validator = jsonschema.Draft202012Validator(schema())
    return [f"{e.json_path}: {e.message}" for e in innermost(validator.iter_errors(document))]


def test_a_run_validates_and_the_schema_is_itself_valid(results):
    jsonschema.Draft202012Validator.check_schema(schema())
    assert problems(results) == []
    assert results["schema"] == schema()["properties"]["schema"]["const"]


def test_the_schema_refuses_what_a_reader_would_misread(results):
    name = next(iter(results["trackers"]))
    nan_without_reason = copy.deepcopy(results)
    tre = nan_without_reason["trackers"][name]["static"]["overall"]["tre"]["norm"]
    tre["mean"] = None
    tre.pop("reason", None)
    assert any("'reason' is a required property" in p for p in problems(nan_without_reason))

    no_tool = copy.deepcopy(results)
    del no_tool["trackers"][name]["tool"]
    assert any("'tool' is a required property" in p for p in problems(no_tool))

    over_one = copy.deepcopy(results)
    over_one["trackers"][name]["static"]["overall"]["detection_rate"] = 1.2
    assert any("detection_rate" in p for p in problems(over_one))

    no_trackers = copy.deepcopy(results)
    no_trackers["trackers"] = {}
    assert problems(no_trackers)


def test_a_cell_of_results_is_typed_down_to_its_interval():
    """TrackerResults.cell: a summary's mean, SD, interval, count and unit; a number
    (a detection rate) as a cell of its mean; THD with the re-run interval beside it;
    a metric with no value keeps its reason; a path to nothing is None."""
    from twin.results import Cell, Results

    tre = {"mean": 3e-4, "sd": 1e-4, "ci95": [2.5e-4, 3.5e-4], "n": 40, "unit": "m"}
    raw = {"schema": "tracking-twin/results/1", "scenario": "s", "seed": 1, "trackers": {"t": {
        "tool": "active", "stream": "ir1",
        "static": {"configurations": {}, "overall": {"tre": {"norm": tre}, "detection_rate": 0.9,
                                                      "fle": {"value": None, "reason": "2D"}}},
        "dynamic": {"frames": 10, "detected": 10, "detection_rate": 1.0, "thd_h": 2e-3,
                    "thd_ci95": {"thd_h": [1.8e-3, 2.4e-3], "thd_s": [1e-3, 2e-3]}},
    }}}  # fmt: skip
    t = Results.from_dict(raw).trackers["t"]
    assert t.cell("static", "overall", "tre", "norm") == Cell(3e-4, 1e-4, (2.5e-4, 3.5e-4), 40, "m")
    assert t.cell("static", "overall", "detection_rate") == Cell(0.9)
    assert t.cell("dynamic", "thd_h") == Cell(2e-3, ci95=(1.8e-3, 2.4e-3))
    fle = t.cell("static", "overall", "fle")
    assert fle.mean is None and fle.reason == "2D"
    assert t.cell("static", "overall", "toe", "angle") is None
