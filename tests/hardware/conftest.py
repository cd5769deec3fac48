"""The firmware built for the board and the simulator's harness, once a session."""

import needs
import pytest


@pytest.fixture(scope="session")
def board_build(tmp_path_factory):
    """(firmware, harness): the sketch's .elf and the simavr harness that runs it."""
    needs.program("avr-g++")
    needs.program("pkg-config")
    from hardware.board_build import build
    from hardware.board_sim import build_harness

    root = tmp_path_factory.mktemp("board")
    return build(root / "firmware"), build_harness(root / "sim")


@pytest.fixture
def simulated_board(board_build, tmp_path):
    """A board running the firmware, its slide 1 mm from the switch (homing is short)."""
    from hardware.board_sim import SimulatedBoard

    firmware, harness = board_build
    with SimulatedBoard(harness, firmware.elf, tmp_path / "pins.log", start_steps=80,
                        static_ram=firmware.static_ram) as board:  # fmt: skip
        yield board
