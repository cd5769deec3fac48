"""A small real run for the cases that damage a run folder."""

import pytest

TINY = """
kind = "bench"
id = "robustness-tiny"
seed = 7
phases = ["static", "dynamic"]

[static]
frames = 3

[[static.configurations]]
name = "C1"
slide = 0.10
yaw = 0.0
pitch = 0.0

[[static.configurations]]
name = "C2"
slide = 0.18
yaw = 0.3491
pitch = 0.0

[dynamic]
duration = 1.0

[[dynamic.waypoints]]
slide = 0.10
yaw = 0.0
pitch = 0.0

[[dynamic.waypoints]]
slide = 0.13
yaw = 0.30
pitch = 0.10

[[dynamic.waypoints]]
slide = 0.08
yaw = 0.0
pitch = 0.35

[[trackers]]
name = "ir-pnp"
"""


@pytest.fixture(scope="session")
def small_run(tmp_path_factory):
    """A complete run folder of ir-pnp: two configurations of 3 frames and a 1 s loop."""
    from twin.cli import main

    root = tmp_path_factory.mktemp("robustness")
    scenario = root / "tiny.toml"
    scenario.write_text(TINY)
    out = root / "run"
    assert main(["bench", "--scenario", str(scenario), "--out", str(out)]) == 0
    return out
