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
