"""`twin score`: an external tracker's log, in each format a user has, scored
against a run's GT: a known injected error comes back within its noise, a
clock offset is found within a frame, a foreign frame is aligned."""

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest
from small_bench import bench_toml

from twin.cli import main
from twin.run_folder import GT_POSE, pose_from_values, read_frames
from twin.trackers.pose_formats import MIRROR_Y, read_log
from twin.transforms import make_T, quat_from_matrix, rotation_from_rpy

SAMPLES = Path(__file__).parents[2] / "docs" / "pose-logs"
SCENARIO = bench_toml("score-small", seed=11, frames=4, configurations=("C1", "C4"), duration=2.0)
#: A tracking system's own frame: where a world-frame log (MRTK, NDI, Motive) sits.
WORLD = make_T(rotation_from_rpy(0.3, -1.1, 2.0), [0.4, -1.2, 2.5])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("score")
    (root / "s.toml").write_text(SCENARIO)
    assert main(["bench", "--scenario", str(root / "s.toml"), "--out", str(root / "run")]) == 0
    return root / "run"


def truth(run):
    cols = read_frames(run)
    T = pose_from_values(np.column_stack([cols[c] for c in GT_POSE]))
    return cols["t"], T


def with_error(T, offset_L=(0.0, 0.0, 0.0), sd=0.0, seed=0):
    """The true poses with a constant offset (m, in L) and Gaussian noise (m per axis)."""
    out = T.copy()
    out[:, :3, 3] += np.asarray(offset_L) + np.random.default_rng(seed).normal(0, sd, (len(T), 3))
    return out


def unity(T):
    """A pose in OpenCV's lens frame as Unity's left-handed one (y up)."""
    return make_T(MIRROR_Y @ T[:3, :3] @ MIRROR_Y, MIRROR_Y @ T[:3, 3])


def write(fmt, path, t, T, lost=()):
    rows = []
    for i, (ti, Ti) in enumerate(zip(t, T, strict=True)):
        gone = i in lost
        if fmt == "csv":
            w, x, y, z = quat_from_matrix(Ti[:3, :3])
            rows.append([ti] + ([""] * 7 if gone else [w, x, y, z, *Ti[:3, 3]]))
        elif fmt == "tum":
            if not gone:
                w, x, y, z = quat_from_matrix(Ti[:3, :3])
                rows.append([ti, *Ti[:3, 3], x, y, z, w])
        elif fmt in ("unity", "mrtk"):
            U = unity(Ti if fmt == "unity" else WORLD @ Ti)
            w, x, y, z = quat_from_matrix(U[:3, :3])
            stamp = ti if fmt == "unity" else int(round(ti * 1e7))
            rows.append([stamp] + ([""] * 7 if gone else [*U[:3, 3], x, y, z, w]))
        elif fmt == "ndi":
            N = WORLD @ Ti
            w, x, y, z = quat_from_matrix(N[:3, :3])
            pose = ["", "", "", "", "", "", ""] if gone else [w, x, y, z, *(N[:3, 3] * 1e3)]
            rows.append([i, ti, "Missing" if gone else "OK", *pose])
        elif fmt == "motive":
            M = WORLD @ Ti
            w, x, y, z = quat_from_matrix(M[:3, :3])
            rows.append([i, ti] + ([""] * 7 if gone else [x, y, z, w, *M[:3, 3]]))
    header = {
        "csv": ["t", "qw", "qx", "qy", "qz", "x", "y", "z"],
        "unity": ["time", "pos_x", "pos_y", "pos_z", "rot_x", "rot_y", "rot_z", "rot_w"],
        "mrtk": ["Timestamp", "PositionX", "PositionY", "PositionZ",
                 "RotationX", "RotationY", "RotationZ", "RotationW"],
        "ndi": ["Frame", "Time", "State", "Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz"],
    }  # fmt: skip
    with open(path, "w", newline="") as f:
        if fmt == "tum":
            f.write("# timestamp tx ty tz qx qy qz qw\n")
            f.writelines(" ".join(f"{v:.9f}" for v in r) + "\n" for r in rows)
            return path
        w = csv.writer(f)
        if fmt == "motive":
            w.writerows([
                ["Format Version", "1.23", "Length Units", "Meters", "Rotation Type", "Quaternion"],
                [], ["", "", "Rigid Body"] * 1 + ["Rigid Body"] * 6,
                ["", "", *["tool"] * 7], ["", "", *["1"] * 7],
                ["", "", *["Rotation"] * 4, *["Position"] * 3],
                ["Frame", "Time (Seconds)", "X", "Y", "Z", "W", "X", "Y", "Z"],
            ])  # fmt: skip
        else:
            w.writerow(header[fmt])
        w.writerows(rows)
    return path


def score(run, log, fmt, tmp_path, capsys, *extra):
    out = tmp_path / f"scored-{fmt}"
    code = main(["score", str(log), "--run", str(run), "--format", fmt, "--out", str(out), *extra])
    assert code == 0, capsys.readouterr().err
    return out, json.loads((out / "results.json").read_text())["trackers"]["external"]


@pytest.mark.parametrize("fmt", ["csv", "tum", "unity"])
def test_a_known_offset_in_the_lens_frame_comes_back(run, tmp_path, capsys, fmt):
    t, T = truth(run)
    offset = np.array([0.002, -0.001, 0.0])  # 2.24 mm, the same in every frame
    log = write(fmt, tmp_path / f"log.{fmt}", t, with_error(T, offset, sd=5e-5), lost=(3,))
    out, r = score(run, log, fmt, tmp_path, capsys)
    tre = r["static"]["overall"]["tre"]
    assert tre["norm"]["mean"] == pytest.approx(np.linalg.norm(offset), abs=1e-4)
    assert tre["x"]["mean"] == pytest.approx(0.002, abs=5e-5)
    assert r["static"]["overall"]["detected"] == r["static"]["overall"]["frames"] - 1
    rows = list(csv.DictReader(open(out / "frames.csv")))
    assert rows[3]["detected"] == "0" and rows[3]["reason"] in (
        "logged as lost",
        "no logged pose within 17 ms",
    )
    assert r["dynamic"]["thd_h"] < 0.004  # the programmed path came along


@pytest.mark.parametrize("fmt", ["mrtk", "ndi", "motive"])
def test_a_world_frame_log_is_aligned_and_scored_within_its_noise(run, tmp_path, capsys, fmt):
    t, T = truth(run)
    sd = 3e-4
    log = write(fmt, tmp_path / f"log-{fmt}.csv", t, with_error(T, sd=sd, seed=4))
    out, r = score(run, log, fmt, tmp_path, capsys, "--align")
    # the tip error is the noise: its norm's mean is a Maxwell's, 1.596 sd
    assert r["static"]["overall"]["tre"]["norm"]["mean"] == pytest.approx(1.596 * sd, rel=0.35)
    info = json.loads((out / "run.json").read_text())["score"]
    T_L_log = np.array(info["T_L_log"])
    err = T_L_log @ WORLD
    assert np.linalg.norm(err[:3, 3]) < 5e-4
    assert np.degrees(np.arccos(np.clip((np.trace(err[:3, :3]) - 1) / 2, -1, 1))) < 0.1


def test_a_clock_offset_of_a_quarter_second_is_found_within_a_frame(run, tmp_path, capsys):
    t, T = truth(run)
    log = write("tum", tmp_path / "late.tum", t - 0.25, with_error(T, sd=5e-5))
    out, r = score(run, log, "tum", tmp_path, capsys, "--sync")
    offset = json.loads((out / "run.json").read_text())["score"]["clock_offset_s"]
    assert offset == pytest.approx(0.25, abs=1 / 30)
    assert r["static"]["overall"]["detection_rate"] == 1.0
    assert re.search(r"clock offset \+2[45]\d\.\d ms", capsys.readouterr().out)


@pytest.mark.parametrize("fmt", ["csv", "tum", "unity", "mrtk", "ndi", "motive"])
def test_the_sample_of_each_format_reads_to_its_documented_pose(fmt):
    """docs/pose-logs/: the same two poses in every format (the README there)."""
    sample = next(SAMPLES.glob(f"{fmt}.*"))
    t, T = read_log(sample, fmt)
    expected = make_T(rotation_from_rpy(0.1, -0.2, 0.3), [0.05, -0.02, 0.45])
    world = WORLD if fmt in ("mrtk", "ndi", "motive") else np.eye(4)
    np.testing.assert_allclose(T[0], world @ expected, atol=1e-6)
    if fmt == "tum":  # TUM has no row for a lost frame
        np.testing.assert_allclose(t, [10.0], atol=1e-6)
    else:
        np.testing.assert_allclose(t, [10.0, 10.0 + 1 / 30], atol=1e-6)
        assert np.isnan(T[1]).all()  # the second row is a logged loss


def test_a_bad_log_is_one_line(run, tmp_path, capsys):
    log = tmp_path / "bad.tum"
    log.write_text("1.0 0 0 0.4 0 0 0\n")
    assert main(["score", str(log), "--run", str(run), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "line 1: 7 values, expected 8 (TUM)" in err and not (tmp_path / "o").exists()


# Real-world clocks: each case scores to the injected error or is refused in one line.
INJECTED = np.array([0.0015, -0.0005, 0.0])  # 1.58 mm at the tip, the same in every frame


def refused(run, log, fmt, tmp_path, capsys, *extra) -> str:
    out = tmp_path / "refused"
    code = main(["score", str(log), "--run", str(run), "--format", fmt, "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()  # nothing left behind
    return err


def test_a_log_stamped_on_the_unix_epoch_is_synced_without_a_large_allocation(
    run, tmp_path, capsys
):
    import tracemalloc

    t, T = truth(run)
    log = write("tum", tmp_path / "epoch.tum", t + 1_734_500_000.0, with_error(T, INJECTED, 5e-5))
    tracemalloc.start()
    out, r = score(run, log, "tum", tmp_path, capsys, "--sync")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 200e6, f"{peak / 1e6:.0f} MB"  # was an attempt at 2.47 TiB
    tre = r["static"]["overall"]["tre"]["norm"]["mean"]
    assert abs(tre - np.linalg.norm(INJECTED)) < 0.25e-3
    info = json.loads((out / "run.json").read_text())["score"]
    assert info["clock_offset_s"] == pytest.approx(-1_734_500_000.0, abs=1 / 30)
    assert info["speed_correlation"]["peak"] > 0.9
    assert "speed correlation" in capsys.readouterr().out


def test_a_hololens_log_in_net_ticks_is_synced_and_aligned(run, tmp_path, capsys):
    t, T = truth(run)
    ticks_s = 63_870_000_000.0  # .NET DateTime ticks of late 2024, as seconds
    log = write("mrtk", tmp_path / "holo.csv", t + ticks_s, with_error(T, sd=3e-4, seed=2))
    out, r = score(run, log, "mrtk", tmp_path, capsys, "--sync", "--align")
    assert r["static"]["overall"]["tre"]["norm"]["mean"] < 0.25e-3 + 1.596 * 3e-4
    assert r["static"]["overall"]["detection_rate"] == 1.0
    report = (out / "report.md").read_text()
    assert "## The scored log" in report and "absorbs any constant error" in report


@pytest.mark.parametrize("late_s", [37.3, 2.5])
def test_a_late_log_without_sync_is_refused_naming_the_offset(run, tmp_path, capsys, late_s):
    t, T = truth(run)
    log = write("tum", tmp_path / "late.tum", t - late_s, with_error(T, INJECTED, 5e-5))
    err = refused(run, log, "tum", tmp_path, capsys)
    assert f"lines up +{late_s:.3f} s later" in err and "--sync" in err
    out, r = score(run, log, "tum", tmp_path, capsys, "--t-offset", f"{late_s}")
    tre = r["static"]["overall"]["tre"]["norm"]["mean"]
    assert abs(tre - np.linalg.norm(INJECTED)) < 0.25e-3
    assert "(given)" in capsys.readouterr().out
    assert "as given (--t-offset)" in (out / "report.md").read_text()


def test_a_motive_take_started_12_s_early_is_found_over_the_whole_overlap(run, tmp_path, capsys):
    """The search was limited to +-5 s and locked onto a wrong peak (RMS 84.6 mm)."""
    t, T = truth(run)
    log = write("motive", tmp_path / "take.csv", t + 12.0, with_error(T, sd=3e-4, seed=5))
    out, r = score(run, log, "motive", tmp_path, capsys, "--align", "--sync")
    info = json.loads((out / "run.json").read_text())["score"]
    assert info["clock_offset_s"] == pytest.approx(-12.0, abs=1 / 30)
    assert info["align_rms_m"] < 1e-3
    assert r["static"]["overall"]["tre"]["norm"]["mean"] < 0.25e-3 + 1.596 * 3e-4


def test_a_log_that_covers_too_little_of_the_run_is_refused(run, tmp_path, capsys):
    t, T = truth(run)
    keep = slice(0, len(t) // 5)  # a fifth of the run
    log = write("tum", tmp_path / "short.tum", t[keep], with_error(T[keep], INJECTED, 5e-5))
    err = refused(run, log, "tum", tmp_path, capsys)
    assert f"of {len(t)} frames have a logged pose" in err and "need 50%" in err


def test_sync_without_evidence_is_refused_and_two_offsets_are_one_too_many(run, tmp_path, capsys):
    t, T = truth(run)
    still = np.repeat(T[:1], len(t), axis=0)  # a log of a tool that never moves
    log = write("tum", tmp_path / "still.tum", t + 100.0, still)
    err = refused(run, log, "tum", tmp_path, capsys, "--sync")
    assert "gives no clear clock offset" in err and "--t-offset" in err
    log = write("tum", tmp_path / "ok.tum", t, with_error(T, INJECTED, 5e-5))
    err = refused(run, log, "tum", tmp_path, capsys, "--sync", "--t-offset", "0")
    assert "use one" in err


def test_random_bytes_are_refused_in_one_line_by_every_reader(run, tmp_path, capsys):
    log = tmp_path / "random.bin"
    log.write_bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    for fmt in ("csv", "tum", "unity", "mrtk", "ndi", "motive"):
        err = refused(run, log, fmt, tmp_path, capsys)
        assert "random.bin" in err


def test_a_wrong_tracker_leaves_no_out(run, tmp_path, capsys):
    """Refused before anything is written (an --out made for it was left empty)."""
    t, T = truth(run)
    log = write("tum", tmp_path / "ok.tum", t, with_error(T, INJECTED, 5e-5))
    err = refused(run, log, "tum", tmp_path, capsys, "--tracker", "no-such-tracker")
    assert "--tracker 'no-such-tracker': the run has" in err


def test_a_known_registration_keeps_the_constant_error_that_align_absorbs(run, tmp_path,
                                                                          capsys):  # fmt: skip
    """A world-frame log (NDI) with a constant 1.58 mm tip error: --registration with the
    known T_L_log scores it within 0.25 mm of the injected error; --align fits it away."""
    t, T = truth(run)
    log = write("ndi", tmp_path / "world.csv", t, with_error(T, INJECTED, 5e-5))
    reg = tmp_path / "T_L_log.json"
    reg.write_text(json.dumps({"T_L_log": np.linalg.inv(WORLD).tolist()}))
    out, r = score(run, log, "ndi", tmp_path, capsys, "--registration", str(reg))
    injected = np.linalg.norm(INJECTED)
    tre = r["static"]["overall"]["tre"]["norm"]["mean"]
    assert abs(tre - injected) < 2.5e-4, tre
    assert "a constant error of the tracker stays in the TRE" in (out / "report.md").read_text()
    _, aligned = score(run, log, "ndi", tmp_path / "aligned", capsys, "--align")
    assert aligned["static"]["overall"]["tre"]["norm"]["mean"] < 0.5 * injected  # absorbed
    err = refused(run, log, "ndi", tmp_path, capsys, "--align", "--registration", str(reg))
    assert "use one" in err
    bad = tmp_path / "bad.txt"
    bad.write_text("1 0 0 0\n0 2 0 0\n0 0 1 0\n0 0 0 1\n")  # a scale, not a rotation
    err = refused(run, log, "ndi", tmp_path, capsys, "--registration", str(bad))
    assert "--registration" in err and "rigid" in err


def test_a_motive_take_of_two_bodies_needs_body_and_scores_the_one_named(run, tmp_path, capsys):
    """Two rigid bodies (a reference frame first, then the tool): refused without
    --body, naming both (the first body was scored silently); --body tool scores it."""
    t, T = truth(run)
    est = with_error(T, INJECTED, 5e-5)
    head = [["Format Version", "1.23", "Length Units", "Meters", "Rotation Type", "Quaternion"],
            [], ["", "", *["Rigid Body"] * 14], ["", "", *["reference"] * 7, *["tool"] * 7],
            ["", "", *["1"] * 7, *["2"] * 7],
            ["", "", *(["Rotation"] * 4 + ["Position"] * 3) * 2],
            ["Frame", "Time (Seconds)", *["X", "Y", "Z", "W", "X", "Y", "Z"] * 2]]  # fmt: skip
    log = tmp_path / "two.csv"
    with open(log, "w", newline="") as f:
        w = csv.writer(f)
        w.writerows(head)
        for i, (ti, Ti) in enumerate(zip(t, est, strict=True)):
            M = WORLD @ Ti
            qw, qx, qy, qz = quat_from_matrix(M[:3, :3])
            w.writerow([i, ti, 0, 0, 0, 1, 0.1, 0.2, 0.3, qx, qy, qz, qw, *M[:3, 3]])
    err = refused(run, log, "motive", tmp_path, capsys, "--align")
    assert "holds 2 rigid bodies (reference, tool): pick one with --body NAME" in err
    err = refused(run, log, "motive", tmp_path, capsys, "--body", "probe")
    assert "--body 'probe'" in err and "reference, tool" in err
    reg = tmp_path / "T_L_log.txt"
    reg.write_text("\n".join(" ".join(map(str, row)) for row in np.linalg.inv(WORLD)) + "\n")
    _, r = score(run, log, "motive", tmp_path, capsys, "--body", "tool", "--registration", str(reg))
    assert abs(r["static"]["overall"]["tre"]["norm"]["mean"] - np.linalg.norm(INJECTED)) < 2.5e-4


def test_a_log_stamped_by_frame_counter_is_refused_or_read_at_its_rate(run, tmp_path, capsys):
    """An NDI export whose time column is a frame counter at 60 Hz: refused in one line
    as it is (it scored 0 frames with exit 0); with --rate 60 it scores the injected
    1.58 mm within 0.25 mm."""
    t, T = truth(run)
    log = write("ndi", tmp_path / "counter.csv", t * 60.0, with_error(T, INJECTED, 5e-5))
    refused(run, log, "ndi", tmp_path, capsys, "--align")
    reg = tmp_path / "T_L_log.json"
    reg.write_text(json.dumps({"T_L_log": np.linalg.inv(WORLD).tolist()}))
    _, r = score(run, log, "ndi", tmp_path, capsys, "--rate", "60", "--registration", str(reg))
    assert abs(r["static"]["overall"]["tre"]["norm"]["mean"] - np.linalg.norm(INJECTED)) < 2.5e-4


def ndi_sample_log(path, t, T, lost=(), rate_hz=60.0, missing_after_face=False):
    """A log in the layout NDI's Combined API sample writes: a reference tool first,
    then the tool, each with its markers; a lost tool is ``Missing`` (after its face
    number in some versions of the sample, in place of it in others)."""
    header = ("#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,"
              "Error,Markers,State,Tx,Ty,Tz")  # fmt: skip
    with open(path, "w", newline="") as f:
        f.write(header + "\n")
        w = csv.writer(f, lineterminator="\n")
        for i, (ti, Ti) in enumerate(zip(t, T, strict=True)):
            frame = int(round(ti * rate_hz))
            marker = ["OK", 100.0, 200.0, 1500.0]
            reference = ["8700449 s/n:0000000A", frame, "Port:1", 0, "Enabled",
                         1, 0, 0, 0, 100.0, 200.0, 1500.0, 0.1, 1, *marker]  # fmt: skip
            if i in lost:
                gone = ["Missing", *[""] * 8]
                tool = ["8700339 s/n:00000001", frame, "Port:2",
                        *([0] if missing_after_face else []), *gone, 0]  # fmt: skip
            else:
                N = WORLD @ Ti
                q = quat_from_matrix(N[:3, :3])
                markers = [2, "OK", 1.0, 2.0, 3.0, "Missing", "", "", ""]
                tool = ["8700339 s/n:00000001", frame, "Port:2", 0, "Enabled",
                        *q, *(N[:3, 3] * 1e3), 0.09, *markers]  # fmt: skip
            w.writerow([2, *reference, *tool])
    return path


def test_the_ndi_sample_layout_reads_to_its_documented_pose():
    """docs/pose-logs/ndi-capi.csv: the README's pose, at 600 and 602 frames of 60 Hz;
    without --rate refused, naming what to give."""
    t, T = read_log(SAMPLES / "ndi-capi.csv", "ndi", rate_hz=60.0)
    expected = make_T(rotation_from_rpy(0.1, -0.2, 0.3), [0.05, -0.02, 0.45])
    np.testing.assert_allclose(T[0], WORLD @ expected, atol=1e-6)
    np.testing.assert_allclose(t, [10.0, 10.0 + 1 / 30], atol=1e-9)
    assert np.isnan(T[1]).all()
    with pytest.raises(ValueError, match="by frame number only: give the tracker's frame rate"):
        read_log(SAMPLES / "ndi-capi.csv", "ndi")


@pytest.mark.parametrize("missing_after_face", [False, True])
def test_an_ndi_sample_log_of_two_tools_needs_body_and_scores_the_one_named(
    run, tmp_path, capsys, missing_after_face
):
    """The Combined API sample's CSV with a reference and the tool: refused without
    --body (naming both) and without --rate; with both, the injected 1.58 mm comes back
    within 0.25 mm and the lost frame is a loss."""
    t, T = truth(run)
    log = ndi_sample_log(tmp_path / "capi.csv", t, with_error(T, INJECTED, 5e-5), lost=(2,),
                         missing_after_face=missing_after_face)  # fmt: skip
    err = refused(run, log, "ndi", tmp_path, capsys, "--rate", "60")
    assert "holds 2 tools (8700449 s/n:0000000A, 8700339 s/n:00000001)" in err
    err = refused(run, log, "ndi", tmp_path, capsys, "--body", "8700339 s/n:00000001")
    assert "--rate HZ" in err
    reg = tmp_path / "T_L_log.txt"
    reg.write_text("\n".join(" ".join(map(str, row)) for row in np.linalg.inv(WORLD)) + "\n")
    _, r = score(run, log, "ndi", tmp_path, capsys, "--body", "8700339 s/n:00000001",
                 "--rate", "60", "--registration", str(reg))  # fmt: skip
    assert abs(r["static"]["overall"]["tre"]["norm"]["mean"] - np.linalg.norm(INJECTED)) < 2.5e-4
    assert r["static"]["overall"]["detected"] == r["static"]["overall"]["frames"] - 1


def test_an_ndi_sample_row_cut_short_is_one_line(run, tmp_path, capsys):
    t, T = truth(run)
    log = ndi_sample_log(tmp_path / "capi.csv", t[:3], T[:3])
    lines = log.read_text().splitlines()
    log.write_text("\n".join([*lines[:2], lines[2][: len(lines[2]) // 2]]) + "\n")
    err = refused(run, log, "ndi", tmp_path, capsys, "--rate", "60", "--body", "Port:2")
    assert "line 3" in err and ("ends at field" in err or "not a number" in err)


@pytest.mark.parametrize("fmt", ["tum", "unity", "motive"])
def test_a_time_that_holds_two_different_poses_is_refused_and_a_repeated_one_kept(
    run, tmp_path, capsys, fmt
):
    """Every stamp twice, the second copy 20 mm off: the log scored with exit 0 and a
    TRE of 17.5 mm where the first copies give 0.03 mm, an arbitrary copy kept for
    each time. It is refused, naming the first such time; the same pose twice is one
    sample."""
    t, T = truth(run)
    twice_t = np.repeat(t, 2)
    moved = np.repeat(T, 2, axis=0)
    moved[1::2] = with_error(T, offset_L=(0.02, 0.0, 0.0))
    err = refused(run, write(fmt, tmp_path / f"twice.{fmt}", twice_t, moved), fmt, tmp_path,
                  capsys)  # fmt: skip
    assert f"{len(t)} times hold two different poses" in err and "poses 1 and 2" in err, err
    same = write(fmt, tmp_path / f"same.{fmt}", twice_t, np.repeat(T, 2, axis=0))
    world = ["--align"] if fmt == "motive" else []  # a motive take is in its own frame
    _, scored = score(run, same, fmt, tmp_path, capsys, *world)
    assert scored["static"]["overall"]["tre"]["norm"]["mean"] < 1e-5


def test_align_on_one_part_keeps_the_error_elsewhere_that_align_absorbs(run, tmp_path, capsys):
    """A world-frame log (NDI) exact at C1, where it was registered, and 2 mm off in L
    everywhere else: --align-on C1 scores C4 at 2 mm and leaves C1 out; --align fits
    the 2 mm of the many off frames away."""
    t, T = truth(run)
    cols = read_frames(run)
    off = np.array([0.002, 0.0, 0.0])
    elsewhere = ~((cols["phase"] == "static") & (cols["config"] == "C1"))
    logged = with_error(T, sd=2e-5)
    logged[elsewhere, :3, 3] += off
    log = write("ndi", tmp_path / "registered.csv", t, logged)
    out, r = score(run, log, "ndi", tmp_path, capsys, "--align-on", "C1")
    c4 = r["static"]["configurations"]["C4"]["tre"]["norm"]["mean"]
    assert c4 == pytest.approx(0.002, abs=1e-4)
    assert "C1" not in r["static"]["configurations"]
    info = json.loads((out / "run.json").read_text())["score"]
    assert info["aligned_on"] == "C1" and info["aligned_frames"] == int((~elsewhere).sum())
    assert info["align_rms_m"] < 1e-4
    assert "rigid fit on `C1`" in (out / "report.md").read_text()
    _, aligned = score(run, log, "ndi", tmp_path / "all", capsys, "--align")
    assert aligned["static"]["configurations"]["C4"]["tre"]["norm"]["mean"] < 0.5e-3
    for part, said in (("C9", "expected static, dynamic, a configuration (C1, C4)"),
                       ("3:1", "expected A:B"), ("1000:2000", "no frame of the run"),
                       ("0:1000", "every frame of the run is in it")):  # fmt: skip
        assert said in refused(run, log, "ndi", tmp_path, capsys, "--align-on", part)
    assert "use one" in refused(run, log, "ndi", tmp_path, capsys, "--align", "--align-on", "C1")
