"""A small real run for the cases that damage a run folder."""

import pytest
from small_bench import bench_toml

TINY = bench_toml("robustness-tiny", seed=7, configurations=("C1", "C2"))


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
