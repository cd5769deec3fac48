"""The sketch's line protocol built on the host (g++ against the Arduino stubs
in firmware_stubs/) and fed the same lines as the emulator: the same replies,
numbered, checksummed, resends answered from memory."""

import shutil
import subprocess
from pathlib import Path

import needs
import pytest

from hardware.emulator import ArmEmulator
from hardware.line import number, verify

SKETCH = Path(__file__).parents[2] / "hardware" / "firmware" / "twin_arm" / "twin_arm.ino"
STUBS = Path(__file__).parent / "firmware_stubs"

LINES = [
    number(0, "M110"),
    number(1, "V"),
    number(2, "$100=80"),
    number(3, "H")[:-1] + "0",  # a damaged byte: asked for again
    number(3, "H"),
    number(5, "G1 S100 Y0 P0"),  # out of sequence
    number(4, "G1 S100 Y10 P-5 F50"),
    number(4, "G1 S100 Y10 P-5 F50"),  # a resend: answered from memory
    number(5, "G1 S250 Y0 P0"),  # beyond the slide
    number(6, "G1 S100 Y0 P0 T0.05"),
    number(7, "Q"),
    number(8, "M400"),
    "V",  # a plain line, as typed in a terminal
]


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    gxx = needs.program("g++")
    build = tmp_path_factory.mktemp("firmware")
    shutil.copyfile(SKETCH, build / "sketch.inc")
    exe = build / "harness"
    subprocess.run(
        [gxx, "-std=c++17", "-Wall", "-Wextra", "-Werror", f"-I{STUBS}", f"-I{build}",
         str(STUBS / "harness.cpp"), "-o", str(exe)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    return exe


def replies_of_firmware(exe, lines):
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True)
    return [block.strip().splitlines() for block in out.stdout.split("---")[:-1]]


def test_the_sketch_answers_as_the_emulator_does(firmware):
    emulator = ArmEmulator(homing_s=0.0)
    try:
        expected = [emulator.dispatch(line) for line in LINES]
    finally:
        emulator.close()
    got = replies_of_firmware(firmware, LINES)
    assert got == expected
    # every reply to a numbered line carries a valid checksum, its last line the number
    for reply in got[:-1]:
        assert all(verify(r) is not None for r in reply), reply
    assert got[4][-1].startswith("ok N3") and got[7] == got[6]
    assert got[3][0].startswith("rs 3") and got[5][0].startswith("rs 4")
    assert verify(got[8][-1]) == "error:3 N5" and got[-1] == ["twin-arm 1.0", "ok"]
