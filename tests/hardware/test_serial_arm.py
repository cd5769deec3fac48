"""SerialArm against the firmware emulator over a real pseudo-terminal."""

import math
import time

import numpy as np
import pytest

from hardware.emulator import RESOLUTION, ArmEmulator  # noqa: E402
from hardware.serial_arm import ArmError, SerialArm  # noqa: E402
from twin.interfaces import JointTrajectory  # noqa: E402
from twin.scenario import load_scenario  # noqa: E402

STEP = np.array(
    [RESOLUTION["S"] / 1000, math.radians(RESOLUTION["Y"]), math.radians(RESOLUTION["P"])]
)


@pytest.fixture
def link():
    emulator = ArmEmulator()
    arm = SerialArm(emulator.port, timeout=1.0, move_timeout=10.0)
    yield emulator, arm
    arm.close()
    emulator.close()


def test_handshake_home_and_the_five_configurations(link):
    emulator, arm = link
    assert arm.version == "twin-arm 1.0"
    arm.home()
    for c in load_scenario("render-v1").configurations:
        state = arm.move_to(c.q)
        # reported positions match the command within the step resolution
        assert np.all(np.abs(state.q - np.array(c.q)) <= STEP / 2 + 1e-9), (c.name, state.q)
        assert not state.moving


def test_out_of_limits_is_refused_before_a_byte_is_sent(link):
    emulator, arm = link
    arm.home()
    sent = len(emulator.commands())
    with pytest.raises(ValueError, match=r"joint 'pitch' = 1 rad is outside its limits"):
        arm.move_to([0.1, 0.0, 1.0])
    assert len(emulator.commands()) == sent


def test_follow_the_dynamic_trajectory(link):
    emulator, arm = link
    arm.home()
    t = np.linspace(0, 1.0, 101)
    q = np.c_[
        0.1 + 0.02 * np.sin(2 * np.pi * t), 0.2 * np.sin(2 * np.pi * t), 0.1 * np.cos(2 * np.pi * t)
    ]
    arm.follow(JointTrajectory(t, q))
    end = arm.wait()
    assert np.all(np.abs(end.q - q[-1]) <= STEP / 2 + 1e-9)
    assert sum(line.startswith("G1") for line in emulator.commands()) >= 20


def test_a_killed_controller_is_a_clear_error_within_the_timeout(link):
    emulator, arm = link
    arm.home()
    arm._command("G1 S150 Y50 P40 F5")  # a slow move, then the controller dies
    emulator.close()
    start = time.monotonic()
    with pytest.raises(ArmError, match=r"serial port .* (went away|no reply within)"):
        arm.wait()
    assert time.monotonic() - start < arm.move_timeout + 1


def moves(emulator):
    """The motion commands the controller executed, in order (its move log)."""
    return [(n, c) for n, c in emulator.executed if c.startswith(("G1", "H"))]


def test_a_garbled_reply_is_resent_under_its_number_and_executed_once(link):
    emulator, arm = link
    arm.home()
    emulator.garble_next = 2  # the status line and its ok
    assert not arm.state().moving  # asked again: a data line may be the one lost
    before, answered = len(moves(emulator)), emulator.resends_answered
    emulator.garble_next = 1  # the ok of a motion command
    state = arm.move_to([0.12, 0.1, -0.1])
    assert np.all(np.abs(state.q - [0.12, 0.1, -0.1]) <= STEP / 2 + 1e-9)
    # sent twice, executed once: the resend was answered from the controller's memory
    assert [c for c in emulator.commands() if c.startswith("G1 S120")] == [
        "G1 S120.0000 Y5.730 P-5.730 F100"
    ] * 2
    assert len(moves(emulator)) == before + 1 and emulator.resends_answered == answered + 1


def test_a_damaged_command_is_asked_for_again(link):
    emulator, arm = link
    arm.home()
    emulator.corrupt_next = 1  # the move's line loses a byte on the way in
    arm.move_to([0.08, -0.2, 0.0])
    g1 = [c for _, c in moves(emulator) if c.startswith("G1")]
    assert g1 == ["G1 S80.0000 Y-11.459 P0.000 F100"]  # refused (rs), resent, run once


def test_every_reply_garbled_is_an_error_within_the_resends(link):
    emulator, arm = link
    arm.home()
    before = len(moves(emulator))
    emulator.garble_every = 1
    start = time.monotonic()
    with pytest.raises(ArmError, match=r"a garbled reply .* to 'G1 S50.0000 .*3 resends\)"):
        arm.move_to([0.05, 0.0, 0.0])
    assert time.monotonic() - start < 4 * arm.timeout + 1
    assert len(moves(emulator)) == before + 1  # four sends, one motion


def test_a_frozen_controller_is_an_error_after_its_timeout(link):
    emulator, arm = link
    arm.home()
    emulator.frozen = True
    start = time.monotonic()
    with pytest.raises(ArmError, match=r"no reply within 1.0 s to '\?' \(line N\d+, 3 resends\)"):
        arm.state()
    assert time.monotonic() - start < 4 * arm.timeout + 1


@pytest.mark.parametrize("phase", ["moving", "streaming", "idle"])
def test_an_unplugged_port_is_one_clear_error_in_every_phase(link, phase):
    emulator, arm = link
    arm.home()
    if phase == "moving":
        arm._command("G1 S150 Y50 P40 F5")
    elif phase == "streaming":
        t = np.linspace(0, 2.0, 41)
        arm.follow(JointTrajectory(t, np.c_[0.1 + 0.02 * t, 0.1 * t, 0.05 * t]))
    emulator.close()
    start = time.monotonic()
    with pytest.raises(ArmError, match=r"(serial port .* went away|no reply within)"):
        arm.wait() if phase != "idle" else arm.move_to([0.1, 0.0, 0.0])
    assert time.monotonic() - start < 4 * arm.move_timeout


def test_controller_errors_are_named(link):
    emulator, arm = link
    with pytest.raises(ArmError, match=r"error:9 \(alarm or not homed\)"):
        arm._command("G1 S10 Y0 P0")
    arm.home()
    arm.stop()
    with pytest.raises(ArmError, match="error:9"):
        arm.move_to([0.05, 0.0, 0.0])


def test_a_missing_port():
    with pytest.raises(ArmError, match="cannot open"):
        SerialArm("/dev/does-not-exist")


def test_twin_hw_emulate_serves_a_port_that_twin_hw_check_finds(capsys):
    import subprocess
    import sys

    from twin.cli import main

    proc = subprocess.Popen(
        [sys.executable, "-m", "twin.cli", "hw", "emulate"], stdout=subprocess.PIPE, text=True
    )
    try:
        line = proc.stdout.readline()
        port = line.split()[3]
        assert line.startswith("arm emulator on /dev/") and "twin-arm 1.0" in line
        assert main(["hw", "check", "--port", port, "--port", "/dev/does-not-exist"]) == 0
        out = capsys.readouterr().out
        assert f"{port}: given with --port; twin-arm 1.0" in out
        assert "/dev/does-not-exist: given with --port; no twin-arm (serial port" in out
        assert "RealSense devices: " in out  # none on CI machines, or their firmware
    finally:
        proc.terminate()
        proc.wait(5)


def test_a_streamed_trajectory_runs_on_its_own_clock(link):
    """Timed moves flow without stops: the arm keeps to the trajectory's time
    (a move-and-stop stream took 2.3 times as long)."""
    emulator, arm = link
    arm.home()
    T = 2.0
    t = np.linspace(0, T, 201)
    s = (1 - np.cos(np.pi * t / T)) / 2  # from rest to rest
    q = np.c_[0.05 + 0.04 * s, 0.4 * s, -0.3 * s]
    trajectory = JointTrajectory(t, q)
    arm.follow(trajectory)
    start, lag = time.monotonic(), []
    while (state := arm.state()).moving:
        elapsed = time.monotonic() - start
        if elapsed < T:
            lag.append(np.abs(state.q - trajectory.at(elapsed)))
        time.sleep(0.02)
    took = time.monotonic() - start
    end = arm.wait()
    assert 0.9 * T < took < T + 0.6
    lag = np.max(lag, axis=0)
    assert lag[0] < 1e-3 and np.degrees(lag[1:]).max() < 1.0, lag  # measured 0.11 mm, 0.1 deg
    assert np.all(np.abs(end.q - q[-1]) <= STEP / 2 + 1e-9)
