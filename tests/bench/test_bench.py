"""`twin bench`: scenario validation, the run folder, reproducibility, an
independent recomputation of the metrics from frames.csv, failures and
interruptions."""

import csv
import json
import re
import shutil
import warnings

import numpy as np
import pytest
from small_bench import bench_toml, write_scenario

from twin.bench.plan import resolve
from twin.cli import main
from twin.paths import scenarios_dir

SMALL = bench_toml("small-v1", seed=7, configurations=("C1", "C4"), duration=0.5,
                   trackers=("ir-pnp@30",), reference="paper-reference-v1",
                   sensor={"image": {"enabled": True}})  # fmt: skip


def strip_timing(d):
    """results.json without its timing fields."""
    if isinstance(d, dict):
        return {k: strip_timing(v) for k, v in d.items() if k != "track_ms_median"}
    if isinstance(d, list):
        return [strip_timing(v) for v in d]
    return d


def scenario_file(tmp_path, text=SMALL):
    return str(write_scenario(tmp_path, text, "small-v1.toml"))


def bench(tmp_path, capsys, *extra, name="run", text=SMALL):
    out = tmp_path / name
    code = main(["bench", "--scenario", scenario_file(tmp_path, text), "--out", str(out), *extra])
    captured = capsys.readouterr()
    return code, out, captured


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    out = tmp / "run"
    assert main(["bench", "--scenario", scenario_file(tmp), "--out", str(out)]) == 0
    return out


def test_run_folder_layout(small_run):
    for f in ("run.json", "frames.csv", "results.json", "report.md", "report.html"):
        assert (small_run / f).exists(), f
    meta = json.loads((small_run / "run.json").read_text())
    assert meta["status"] == "complete" and meta["seed"] == 7 and meta["real_time_factor"] > 0
    assert {"twin", "mujoco", "numpy"} <= set(meta["versions"]) and meta["machine"]["cores"]
    gl = meta["backend_info"]  # the OpenGL device the frames came from, as its driver names it
    assert gl["renderer"].strip() and gl["gl_version"][0].isdigit()
    assert (
        f"Rendered with {gl['renderer']} (OpenGL {gl['gl_version']})."
        in (small_run / "report.md").read_text()
    )
    with open(small_run / "frames.csv") as f:
        rows = list(csv.DictReader(f))
    static = [r for r in rows if r["phase"] == "static"]
    assert len(static) == 6 and {r["config"] for r in static} == {"C1", "C4"}
    dynamic = [r for r in rows if r["phase"] == "dynamic"]
    assert len(dynamic) >= 15  # 0.5 s at 30 frames/s
    for key in (
        "tracker",
        "frame",
        "t",
        "detected",
        "reason",
        "qw",
        "gt_z",
        "tip_x",
        "gt_tip_z",
        "fre",
        "reproj_px",
        "n_markers",
        "track_ms",
    ):
        assert key in rows[0]
    for name in (
        "ir-pnp_static_est.tum",
        "ir-pnp_static_gt.tum",
        "ir-pnp_dynamic_est.tum",
        "ir-pnp_dynamic_programmed.csv",
    ):
        assert (small_run / "trajectories" / name).exists()
    line = (small_run / "trajectories" / "ir-pnp_static_gt.tum").read_text().splitlines()[0].split()
    assert len(line) == 8  # t tx ty tz qx qy qz qw
    report = (small_run / "report.md").read_text()
    for heading in (
        "Table 2",
        "Table 3",
        "Table 4",
        "Table 5",
        "THD",
        "Ground-truth uncertainty",
        "Beside the paper",
    ):
        assert heading in report


def test_results_recomputed_from_frames_csv(small_run):
    """TRE, TOE and TJM from the CSV with plain numpy/scipy match results.json
    (to 1 nm and 1e-7 rad: the CSV keeps 9 significant digits)."""
    from scipy.spatial.transform import Rotation

    res = json.loads((small_run / "results.json").read_text())["trackers"]["ir-pnp"]["static"]
    with open(small_run / "frames.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] == "static"]
    for config in ("C1", "C4"):
        rs = [r for r in rows if r["config"] == config]
        tip = np.array([[float(r[f"tip_{a}"]) for a in "xyz"] for r in rs])
        gt = np.array([[float(r[f"gt_tip_{a}"]) for a in "xyz"] for r in rs])
        e = tip - gt
        d = res["configurations"][config]
        assert d["tre"]["x"]["mean"] == pytest.approx(e[:, 0].mean(), abs=1e-9)
        assert d["tre"]["norm"]["mean"] == pytest.approx(np.linalg.norm(e, axis=1).mean(), abs=1e-9)
        assert d["tjm"]["norm"] == pytest.approx(np.linalg.norm(tip.std(axis=0, ddof=1)), abs=1e-9)

        def q(r, p):
            return [float(r[f"{p}q{a}"]) for a in "xyzw"]

        ang = [
            (Rotation.from_quat(q(r, "")) * Rotation.from_quat(q(r, "gt_")).inv()).magnitude()
            for r in rs
        ]
        assert d["toe"]["angle"]["mean"] == pytest.approx(np.mean(ang), abs=1e-7)


def test_same_seed_gives_identical_results(small_run, tmp_path, capsys):
    code, again, _ = bench(tmp_path, capsys, name="again")
    assert code == 0

    a = strip_timing(json.loads((small_run / "results.json").read_text()))
    b = strip_timing(json.loads((again / "results.json").read_text()))
    assert a == b


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace("seed = 7", "seed = 7\ncolour = 1"), r"colour: unknown key"),
        (
            lambda s: s.replace("frames = 3", "frames = 0"),
            r"static.frames = 0: expected an integer in \[1, 100000\]",
        ),
        (
            lambda s: s.replace("fps = 30", 'fps = "fast"'),
            r"trackers\[0\].fps = 'fast': expected an integer|fps = 'fast'",
        ),
        (
            lambda s: s.replace('name = "ir-pnp"', 'name = "ir-pnp"\ntool = "passive"'),
            r"trackers.tool = 'passive' for ir-pnp: it tracks a tool with ir_led markers",
        ),
        (
            lambda s: s.replace('name = "ir-pnp"', 'name = "vuforia"'),
            r"trackers.name = 'vuforia': expected one of",
        ),
        (
            lambda s: s.replace("yaw = 0.1745", "yaw = 2.0"),
            r"joint 'yaw' = 2 rad is outside its limits",
        ),
    ],
)
def test_bad_scenarios_are_one_line_and_exit_2(tmp_path, capsys, edit, message):
    code, out, captured = bench(tmp_path, capsys, text=edit(SMALL))
    assert code == 2, captured.err
    assert len(captured.err.strip().splitlines()) == 1
    assert re.search(message, captured.err), captured.err
    assert not out.exists()


def test_unwritable_out_and_existing_run(tmp_path, capsys, small_run):
    code = main(["bench", "--scenario", scenario_file(tmp_path), "--out", str(small_run)])
    assert code == 2 and "exists and is not empty" in capsys.readouterr().err
    code = main(["bench", "--scenario", scenario_file(tmp_path), "--out", "/proc/twin-run"])
    assert code == 2 and "not writable" in capsys.readouterr().err


def test_a_tracker_that_raises_is_recorded_and_the_run_goes_on(tmp_path, capsys, monkeypatch):
    from twin.trackers.ir_pnp import IrPnpTracker

    calls = {"n": 0}
    original = IrPnpTracker.track

    def flaky(self, frames):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("simulated tracker bug")
        return original(self, frames)

    monkeypatch.setattr(IrPnpTracker, "track", flaky)
    code, out, _ = bench(tmp_path, capsys, "--workers", "1")  # the patch is in this process
    assert code == 0
    with open(out / "frames.csv") as f:
        rows = list(csv.DictReader(f))
    failed = [r for r in rows if "simulated tracker bug" in r["reason"]]
    assert len(failed) == 1 and failed[0]["detected"] == "0"
    assert failed[0]["reason"] == "tracker raised RuntimeError: simulated tracker bug"
    # the run went on: every later frame was tracked and recorded
    after = rows[rows.index(failed[0]) + 1 :]
    assert len(after) >= 15 and sum(r["detected"] == "1" for r in after) >= len(after) - 2


def test_interrupt_then_resume_gives_the_uninterrupted_results(
    small_run, tmp_path, capsys, monkeypatch
):
    import twin.bench.capture

    original = twin.bench.capture.safe_track
    calls = {"n": 0}

    def interrupting(tracker, frames, stream):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return original(tracker, frames, stream)

    monkeypatch.setattr(twin.bench.capture, "safe_track", interrupting)
    code, out, captured = bench(tmp_path, capsys, "--workers", "1")
    assert code == 130 and "interrupted" in captured.err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted"
    with open(out / "frames.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4  # every frame tracked before the interruption
    assert [r["config"] for r in rows] == ["C1", "C1", "C1", "C4"]
    assert (out / "report.md").exists()
    assert meta["completed_units"] == ["ir-pnp/static/C1"]

    monkeypatch.setattr(twin.bench.capture, "safe_track", original)
    assert main(["bench", "--resume", str(out)]) == 0
    capsys.readouterr()
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete" and len(meta["resumed"]) == 1
    assert strip_timing(json.loads((out / "results.json").read_text())) == strip_timing(
        json.loads((small_run / "results.json").read_text())
    )
    # the frames themselves are the same, to the last digit
    with open(out / "frames.csv") as f, open(small_run / "frames.csv") as g:
        a, b = list(csv.DictReader(f)), list(csv.DictReader(g))
    assert [{k: v for k, v in r.items() if k != "track_ms"} for r in a] == [
        {k: v for k, v in r.items() if k != "track_ms"} for r in b
    ]
    code = main(["bench", "--resume", str(out)])
    assert code == 2 and "the run is complete" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name", ["paper-v1", "paper-static-v1", "paper-dynamic-v1", "quick-v1", "exact-v1"]
)
def test_shipped_bench_scenarios(name):
    s = resolve(name).scenario
    assert {t.name for t in s.trackers} == {
        "image-target",
        "aruco",
        "rgbd-spheres",
        "ir-pnp",
        "ir-stereo",
    }
    pairing = {t.name: (t.tool, t.emitter) for t in s.trackers}
    assert pairing["rgbd-spheres"] == ("passive", True) and pairing["ir-pnp"] == ("active", False)
    if s.static:
        assert len(s.static.configurations) == 5
    assert (scenarios_dir() / f"{name}.toml").exists()


def test_evo_ape_on_the_tum_files_agrees_with_the_run(small_run):
    """evo (the field's trajectory tool, as `evo_ape tum` runs it) on the exported
    TUM files gives the same translation errors as frames.csv."""
    from evo.core import metrics, sync
    from evo.tools import file_interface

    for phase in ("static", "dynamic"):
        ref = file_interface.read_tum_trajectory_file(
            str(small_run / "trajectories" / f"ir-pnp_{phase}_gt.tum")
        )
        est = file_interface.read_tum_trajectory_file(
            str(small_run / "trajectories" / f"ir-pnp_{phase}_est.tum")
        )
        ref, est = sync.associate_trajectories(ref, est, max_diff=1e-4)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((ref, est))
        with open(small_run / "frames.csv") as f:
            rows = [r for r in csv.DictReader(f) if r["phase"] == phase and r["detected"] == "1"]
        ours = np.array(
            [np.linalg.norm([float(r[a]) - float(r[f"gt_{a}"]) for a in "xyz"]) for r in rows]
        )
        assert len(ape.error) == len(ours)
        np.testing.assert_allclose(np.sort(ape.error), np.sort(ours), atol=2e-9)
        assert ape.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(
            np.sqrt(np.mean(ours**2)), abs=2e-9
        )


def test_evo_ape_on_the_tip_files_is_the_tre(small_run):
    """`evo_ape tum <tip_gt> <tip_est> -r trans_part` is results.json's static TRE."""
    from evo.core import metrics, sync
    from evo.tools import file_interface

    results = json.loads((small_run / "results.json").read_text())["trackers"]
    for name, r in results.items():
        folder = small_run / "trajectories"
        ref = file_interface.read_tum_trajectory_file(str(folder / f"{name}_static_tip_gt.tum"))
        est = file_interface.read_tum_trajectory_file(str(folder / f"{name}_static_tip_est.tum"))
        ref, est = sync.associate_trajectories(ref, est, max_diff=1e-4)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((ref, est))
        tre = r["static"]["overall"]["tre"]["norm"]
        assert len(ape.error) == tre["n"]
        # the TUM files keep 1 nm: a still tool's GT rounds the same way in every frame
        assert ape.get_statistic(metrics.StatisticsType.mean) == pytest.approx(
            tre["mean"], abs=2e-9
        )


def test_image_space_fle_for_the_pnp_method(small_run):
    """docs/metrics.md: a monocular method's FLE is the detected minus the projected true centre."""
    res = json.loads((small_run / "results.json").read_text())["trackers"]["ir-pnp"]["static"]
    fle_px = res["overall"]["fle_px"]
    assert fle_px["unit"] == "px" and fle_px["n"] == 6
    assert 0 < fle_px["mean"] < 0.3  # sub-pixel centroids on 8x multisampled IR
    assert res["overall"]["fle"]["reason"] == "not measured by this method"


def test_compare_two_runs(small_run, capsys, tmp_path):
    code = main(["compare", str(small_run), str(small_run), "--out", str(tmp_path / "cmp.md")])
    out = capsys.readouterr().out
    assert code == 0 and "| ir-pnp | TRE |" in out and "+0.000" in out
    assert (tmp_path / "cmp.md").read_text() == out
    code = main(["compare", str(small_run), str(tmp_path / "nothing")])
    assert code == 2 and "nothing is not a run folder" in capsys.readouterr().err


def test_compare_any_number_of_runs_as_json_and_a_figure(small_run, capsys, tmp_path):
    """Three runs, the last with its TRE doubled: each against the first, in SI."""
    runs = [tmp_path / n for n in ("a", "b", "c")]
    for r in runs:
        shutil.copytree(small_run, r)
    res = json.loads((runs[2] / "results.json").read_text())
    tre = res["trackers"]["ir-pnp"]["static"]["overall"]["tre"]["norm"]
    tre["mean"] *= 2
    (runs[2] / "results.json").write_text(json.dumps(res))
    fig = tmp_path / "cmp.png"
    code = main(["compare", *map(str, runs), "--json", "--figure", str(fig)])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and [r["path"] for r in data["runs"]] == list(map(str, runs))
    row = next(r for r in data["rows"] if r["tracker"] == "ir-pnp" and r["metric"] == "TRE")
    a = row["values"][0]
    assert row["values"] == [a, a, 2 * a] and row["minus_first"] == [0.0, a]
    assert row["distinguishable"] == [False, a > data["U_3d"]]
    assert fig.stat().st_size > 5000
    assert main(["compare", str(runs[0])]) == 2
    assert "compare needs two runs or more: 1 given" in capsys.readouterr().err


def test_a_tracker_that_never_detects_still_gets_its_report(tmp_path, capsys):
    """One LED of four covered: ir-pnp, which needs all four, detects nothing, while
    ir-stereo goes on.  The run's report is written, with no comparison of a mean
    TRE that does not exist (once a traceback), and nothing warns of an empty mean."""
    from small_bench import bench_toml

    toml = bench_toml("never-detects", seed=5, frames=3, trackers=("ir-pnp", "ir-stereo"))
    (tmp_path / "s.toml").write_text(toml + "\n[scene]\ncovered_share = 0.25\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code = main(["-q", "bench", "--scenario", str(tmp_path / "s.toml"), "--out",
                     str(tmp_path / "run"), "--workers", "1"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    static = results["trackers"]
    assert static["ir-pnp"]["static"]["configurations"]["C1"]["detection_rate"] == 0.0
    assert static["ir-stereo"]["static"]["configurations"]["C1"]["detection_rate"] == 1.0
    (flag,) = results["comparisons"]["distinguishable_given_U3d"]
    assert flag == {"trackers": ["ir-pnp", "ir-stereo"], "difference": None,
                    "distinguishable": None}  # fmt: skip
    assert "| ir-pnp vs ir-stereo | - | - |" in (tmp_path / "run" / "report.md").read_text()
