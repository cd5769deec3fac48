"""The Ray executor's tests, collected only by ``test_ray_inside_its_loopback_namespace``
(tests/bench/test_executors.py), which runs this file in a network namespace with
loopback only: the one place a local Ray cluster starts."""

import pytest

from tests.bench.test_executors import _check, _table, _tasks, check_killed_mid_task
from twin.bench.executors import RayExecutor
from twin.bench.loopback import only_loopback


@pytest.fixture(scope="module")
def ray_executor():
    assert only_loopback()
    executor = RayExecutor(None, 2)
    yield executor
    executor.close()


def test_ray_runs_again_a_task_whose_worker_died(tmp_path, ray_executor):
    done: list[str] = []
    ray_executor.run(_tasks(tmp_path), done.append)
    _check(tmp_path, done)


def test_a_worker_killed_from_outside_mid_unit_loses_and_doubles_nothing(tmp_path, ray_executor):
    check_killed_mid_task(tmp_path, ray_executor)


def test_ray_gives_the_pools_table(tmp_path, ray_executor):
    from twin.cli import main

    pool, ray = tmp_path / "pool", tmp_path / "ray"
    assert main(["sweep", "smoke-study", "--out", str(pool), "--workers", "2"]) == 0
    assert main(["sweep", "smoke-study", "--out", str(ray), "--ray"]) == 0  # the running cluster
    assert _table(ray) == _table(pool) and len(_table(pool)) == 4 * 7
