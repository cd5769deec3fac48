"""Where a study's units run: a local process pool (the default) or Ray (the
``cluster`` extra: a local ``ray.init()`` or an existing cluster's address).
One task per unit; each task writes only its unit's folder and starts by
clearing it, so a task run again after its worker died leaves one copy, and
any executor or worker count gives the same results.

``run(tasks, done)`` calls ``done(key)`` as each unit finishes, in the order
they finish.  A worker that dies takes its task with it: the task runs again
(up to ``RETRIES`` times) on a fresh worker.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Protocol

from twin.errors import UsageError

#: Runs of one task after its worker died, before the study gives up on it.
RETRIES = 3


@dataclass(frozen=True)
class Task:
    """One unit: ``fn(*args)`` runs it (a module-level function: it travels to workers)."""

    key: str
    fn: Callable[..., object]
    args: tuple
    #: the folder the task owns and writes (one of its ``args``): on Ray the task
    #: writes it on its node and it comes back packed, so no filesystem is shared
    folder: str | None = None


class UnitFailed(RuntimeError):
    """A unit's task kept failing, or raised an error of its own."""


@dataclass(frozen=True)
class Placement:
    """Where a unit ran: the ``node`` (this machine's host name for the pool; a Ray
    node's host and id) and the ``attempts`` it took (more than 1: its worker or its
    node died and it ran again)."""

    node: str
    attempts: int


class Executor(Protocol):
    """Runs tasks, calling ``done(key)`` as each finishes; ``workers`` run at once;
    ``placements`` where each finished task ran."""

    name: str
    workers: int
    placements: dict[str, Placement]

    def run(self, tasks: Sequence[Task], done: Callable[[str], None]) -> None: ...

    def close(self) -> None: ...


#: Linux's prctl option that has the kernel signal a process when its parent dies.
PR_SET_PDEATHSIG = 1


def render_threads(workers: int) -> int:
    """Threads for each worker's CPU renderer (Mesa's llvmpipe, ``LP_NUM_THREADS``):
    the cores shared out between the workers, so that the workers' renderers do not
    fight for them (llvmpipe takes every core by default, in every worker)."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def _worker_start(parent: int, threads: int = 0) -> None:
    """A worker leaves Ctrl-C to the parent, which ends the workers itself (a worker
    that took it would report it as its task's result and take the next); and it dies
    with its parent: a parent killed outright (SIGKILL, an out-of-memory kill) cannot
    end its workers, and orphans would finish their units, then idle for ever
    holding the caller's stdout and stderr.  ``threads``: its renderer's and
    OpenCV's share of the cores, unless the caller set ``LP_NUM_THREADS`` itself
    for the renderer (0: llvmpipe's and OpenCV's own)."""
    if threads:
        os.environ.setdefault("LP_NUM_THREADS", str(threads))
        import cv2  # its own thread pool, as the renderer's: the workers' share of the cores

        cv2.setNumThreads(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request took hold
        os._exit(1)


def unguarded_call() -> tuple[str, int] | None:
    """Where the running script calls into the twin at its top level outside an
    ``if __name__ == "__main__":`` block (its file and line), None when it does not.
    The pool spawns its workers, and each imports the script again as
    ``__mp_main__``: a call there would run again in every worker."""
    import ast

    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals.get("__name__") == "__main__":
            break
        frame = frame.f_back
    if frame is None:
        return None
    spec = frame.f_globals.get("__spec__")
    if spec is not None and spec.name.split(".")[-1] == "__main__":
        return None  # python -m package: multiprocessing does not run a __main__ again
    path = frame.f_globals.get("__file__")
    if not path or not os.path.isfile(path):
        return None  # an interactive session or python -c: nothing is imported again
    line = frame.f_lineno
    try:
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)
    except (OSError, SyntaxError, UnicodeDecodeError):
        return None

    def guards(node: ast.AST) -> bool:
        test = getattr(node, "test", None)
        names = {getattr(n, "id", None) for n in ast.walk(test)} if test is not None else set()
        values = {getattr(n, "value", None) for n in ast.walk(test)} if test is not None else set()
        return isinstance(node, ast.If) and "__name__" in names and "__main__" in values

    for node in tree.body:
        start, end = node.lineno, getattr(node, "end_lineno", node.lineno)
        if start <= line <= end:
            return None if guards(node) else (path, line)
    return None


class MainNotGuarded(UsageError):
    """A script calls the twin's pool at its top level, unguarded (see ``unguarded_call``)."""


def refuse_unguarded() -> None:
    """MainNotGuarded, naming the script's line, when the running script calls the
    twin at its top level unguarded: called before a run, study or selection writes
    anything, and by the pool itself."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if path is not None and getattr(main, "__spec__", None) is None and not os.path.isfile(path):
        raise MainNotGuarded(
            f"a script read as {path} (python - < FILE): the twin's worker processes import "
            "the script again and cannot read it; run it from its file (python FILE), or "
            "pass workers=1"
        )
    where = unguarded_call()
    if where is not None:
        path, line = where
        name = os.path.basename(path)
        raise MainNotGuarded(
            f"{name}, line {line}: the twin's worker processes import {name} again and "
            'would run this call in each; put it under `if __name__ == "__main__":` (or '
            "pass workers=1)"
        )


class LocalPool:
    """A process pool of ``workers`` spawned processes (a forked one inherits the
    parent's EGL/llvmpipe state and hangs), kept from one ``run`` to the next until
    ``close``: the runs of ``--rigs N`` and a calibration's evaluations do not each
    pay ~1 s to spawn the workers and import the twin again.  A pool whose worker
    died, or whose run was stopped (Ctrl-C, a unit's error), is ended and the next
    run starts a new one."""

    name = "pool"

    def __init__(self, workers: int, share: bool = True) -> None:
        refuse_unguarded()
        self.workers = max(1, workers)
        self.share = share  # each worker's renderer on its share of the cores
        self._pool: ProcessPoolExecutor | None = None
        self.placements: dict[str, Placement] = {}

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_worker_start,
                initargs=(os.getpid(), render_threads(self.workers) if self.share else 0),
            )
        return self._pool

    def run(self, tasks: Sequence[Task], done: Callable[[str], None]) -> None:
        left = {t.key: t for t in tasks}
        deaths = dict.fromkeys(left, 0)
        while left:
            pool = self._executor()
            futures = {pool.submit(t.fn, *t.args): k for k, t in left.items()}
            try:
                pending = set(futures)
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        f.result()
                        key = futures[f]
                        del left[key]
                        self.placements[key] = Placement(_host(), deaths[key] + 1)
                        done(key)
            except BrokenProcessPool:
                # a worker died: every unfinished task runs again on a new pool
                self._pool = None
                pool.shutdown(wait=True)
                for key in left:
                    deaths[key] += 1
                    if deaths[key] > RETRIES:
                        raise UnitFailed(f"{key}: its worker died {deaths[key]} times") from None
            except BaseException:  # Ctrl-C or a unit's error: end the workers now
                self._pool = None
                _end_workers(pool)
                raise

    def close(self) -> None:
        """Shut the workers down (they finish nothing: every run has returned)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def _host() -> str:
    import socket

    return socket.gethostname()


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and terminate the workers (Python 3.14's
    ``terminate_workers``; before it, the pool's process table)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


#: Seconds between looks at the Ray cluster's nodes while no unit finishes.
NODE_CHECK_S = 5.0


class VersionMismatch(UsageError):
    """A Ray node runs another version of the twin than the command (or none)."""


def _ray_unit(fn: Callable[..., object], args: tuple, folder: str | None) -> tuple[str, bytes]:
    """A unit on a Ray worker: ``fn(*args)``; the id of the node that ran it and, for
    a task that owns ``folder``, that folder as written on the node (a gzipped tar:
    the command's folder may be on another machine)."""
    import io
    import tarfile
    import tempfile

    import ray

    node = ray.get_runtime_context().get_node_id()
    if folder is None:
        fn(*args)
        return node, b""
    with tempfile.TemporaryDirectory(prefix="tracking-twin-unit-") as tmp:
        here = os.path.join(tmp, "unit")
        fn(*(here if a == folder else a for a in args))
        packed = io.BytesIO()
        with tarfile.open(fileobj=packed, mode="w:gz") as tar:
            tar.add(here, arcname=".")
        return node, packed.getvalue()


def _unpack(packed: bytes, folder: str) -> None:
    """A unit's folder as its node wrote it, in place of whatever was at ``folder``
    (a cut earlier attempt's); tarfile's ``data`` filter refuses a member that
    climbs out of the folder, a link out of it, or a device."""
    import io
    import shutil
    import tarfile

    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    with tarfile.open(fileobj=io.BytesIO(packed), mode="r:gz") as tar:
        tar.extractall(folder, filter="data")


def plugin_packages() -> list:
    """The top-level packages of the installed tracker, tool and camera plugins (their
    entry points' modules), imported: what Ray ships to every node with a run
    (``runtime_env``'s ``py_modules``), so a plugin installed only where the command
    runs works on the cluster's nodes.  A plugin that fails to import is left to be
    named where one of its parts is asked for."""
    import importlib
    from importlib.metadata import entry_points

    from twin.camera_spec import CAMERA_GROUP
    from twin.tools import TOOL_GROUP
    from twin.trackers.plugins import GROUP as TRACKER_GROUP

    found: dict[str, object] = {}
    for group in (TRACKER_GROUP, TOOL_GROUP, CAMERA_GROUP):
        for ep in entry_points(group=group):
            top = ep.value.split(":")[0].split(".")[0]
            if top == "twin" or top in found:
                continue
            try:
                module = importlib.import_module(top)
            except Exception:  # noqa: BLE001 - named where its part is asked for
                continue
            if getattr(module, "__path__", None):  # a package: Ray ships its folder
                found[top] = module
    return list(found.values())


def _twin_version() -> str:
    """The twin's version where this runs (a Ray node's own installation)."""
    from twin import __version__

    return __version__


class RayExecutor:
    """Ray: a local cluster of ``workers`` CPUs (``address`` None), or the cluster at
    ``address`` ("auto", "HOST:6379", "ray://host:10001"), each of whose nodes must run
    the command's version of the twin (checked when it connects).  A unit whose
    worker or node died runs again elsewhere (up to ``RETRIES`` times; its
    placement says so); a cluster with no CPU left stops the run with UnitFailed."""

    name = "ray"

    def __init__(self, address: str | None, workers: int) -> None:
        try:
            import ray
        except ImportError:
            raise UnitFailed("--ray needs Ray: pip install 'tracking-twin[cluster]'") from None
        self.ray, self.workers = ray, max(1, workers)
        self.placements: dict[str, Placement] = {}
        if not ray.is_initialized():
            if address:
                shipped = plugin_packages()
                env = {"runtime_env": {"py_modules": shipped}} if shipped else {}
                ray.init(address=address, include_dashboard=False, log_to_driver=False, **env)
                self.workers = int(ray.cluster_resources().get("CPU", 1))
                try:
                    self.check_versions()
                except VersionMismatch:
                    ray.shutdown()
                    raise
            else:
                from twin.bench.loopback import only_loopback

                if not only_loopback():
                    raise UnitFailed(
                        "a local Ray cluster binds every network interface, so it starts only "
                        "in a loopback-only network namespace: run it with `twin ... --ray` "
                        "(which starts one; twin.bench.loopback.run_confined from Python), "
                        "or give the address of a cluster you run"
                    )
                # "local": a cluster of this command's own, never one that another
                # command on this machine started (its address file is in a shared /tmp)
                ray.init(address="local", num_cpus=max(1, workers), include_dashboard=False,
                         log_to_driver=False, _node_ip_address="127.0.0.1")  # fmt: skip

    def _nodes(self) -> list[dict]:
        """The cluster's live nodes that have CPUs (the ones units run on)."""
        return [n for n in self.ray.nodes()
                if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) > 0]  # fmt: skip

    @staticmethod
    def _label(node: dict) -> str:
        return f"{node.get('NodeManagerAddress', '?')}/{node['NodeID'][:8]}"

    def check_versions(self) -> None:
        """VersionMismatch, naming the node and both versions, when a node with CPUs
        runs another version of the twin than this command, or cannot import it."""
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        from twin import __version__

        probe = self.ray.remote(num_cpus=0, max_retries=0)(_twin_version)
        nodes = self._nodes()
        refs = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
            n["NodeID"], soft=False)).remote() for n in nodes]  # fmt: skip
        for node, ref in zip(nodes, refs, strict=True):
            try:
                theirs = self.ray.get(ref, timeout=300)
            except Exception as e:  # no twin there, or a broken one
                raise VersionMismatch(f"Ray node {self._label(node)} cannot import the twin "
                                      f"({type(e).__name__}): install tracking-twin=="
                                      f"{__version__} on every node") from None  # fmt: skip
            if theirs != __version__:
                raise VersionMismatch(f"Ray node {self._label(node)} has tracking-twin "
                                      f"{theirs}, this command {__version__}: install the "
                                      "same version on every node")  # fmt: skip

    def run(self, tasks: Sequence[Task], done: Callable[[str], None]) -> None:
        ray = self.ray
        # lost with its worker or node: run again; a unit's own error is raised as is
        lost = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                ray.exceptions.LocalRayletDiedError, ray.exceptions.ObjectLostError)  # fmt: skip
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_unit)
        attempts = {t.key: 0 for t in tasks}
        refs: dict = {}

        def submit(t: Task) -> None:
            attempts[t.key] += 1
            refs[remote.remote(t.fn, t.args, t.folder)] = t

        for t in tasks:
            submit(t)
        while refs:
            finished, _ = ray.wait(list(refs), num_returns=1, timeout=NODE_CHECK_S)
            if not finished:
                if not self._nodes():
                    left = sorted(t.key for t in refs.values())
                    raise UnitFailed(f"the Ray cluster has no node with a CPU left; "
                                     f"{len(left)} units did not finish ({', '.join(left[:5])}"
                                     f"{', ...' if len(left) > 5 else ''})")  # fmt: skip
                continue
            t = refs.pop(finished[0])
            try:
                node_id, packed = ray.get(finished[0])
            except lost:
                if attempts[t.key] > RETRIES:
                    raise UnitFailed(f"{t.key}: its worker or node died {attempts[t.key]} "
                                     "times") from None  # fmt: skip
                submit(t)
                continue
            if t.folder is not None:
                _unpack(packed, t.folder)
            node = next((n for n in ray.nodes() if n["NodeID"] == node_id), {"NodeID": node_id})
            self.placements[t.key] = Placement(self._label(node), attempts[t.key])
            done(t.key)

    def close(self) -> None:
        self.ray.shutdown()
