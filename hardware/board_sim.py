"""The firmware on a simulated board: the ATmega328P's ``.elf``
(``hardware.board_build``) run cycle by cycle in simavr by a small harness
(``hardware/firmware/board_sim/board_sim.c``, built here from Debian's
``libsimavr-dev``), its UART0 on a pseudo-terminal that ``SerialArm`` opens like
a real port, its limit switch closed while the slide is at or behind home, and
every change of its STEP, DIR, ENABLE and servo pins logged with its cycle;
``read_pins`` turns that log into what the board executed.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HARNESS = Path(__file__).parent / "firmware" / "board_sim" / "board_sim.c"
PACKAGES = ("simavr", "libsimavr-dev", "libsimavrparts1", "libelf-dev", "pkg-config")
CLOCK_HZ = 16_000_000


class BoardSimError(RuntimeError):
    """The simulator is missing, its harness did not build, or it did not start."""


def build_harness(out: Path) -> Path:
    """Compile the harness against simavr into ``out/board_sim``."""
    gcc, pkg = shutil.which("gcc"), shutil.which("pkg-config")
    if gcc is None or pkg is None:
        raise BoardSimError(f"gcc or pkg-config is missing: apt-get install {' '.join(PACKAGES)}")
    flags = subprocess.run([pkg, "--cflags", "--libs", "simavr", "simavrparts"],
                           capture_output=True, text=True)  # fmt: skip
    if flags.returncode:
        raise BoardSimError(f"simavr is missing: apt-get install {' '.join(PACKAGES)}")
    out.mkdir(parents=True, exist_ok=True)
    exe = out / "board_sim"
    done = subprocess.run([gcc, "-O2", "-Wall", "-Wextra", "-Werror", str(HARNESS), "-o", str(exe),
                           *flags.stdout.split(), "-lpthread", "-lutil", "-lelf"],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode:
        raise BoardSimError(f"the harness did not build:\n{done.stderr.strip()}")
    return exe


class SimulatedBoard:
    """The board running: ``port`` its UART's pty, ``pins`` the log of its pins.
    ``start_steps``: where the slide starts, steps from the switch."""

    def __init__(
        self, harness: Path, elf: Path, pins: Path, start_steps: int = 800,
        static_ram: int | None = None,
    ) -> None:  # fmt: skip
        self.pins = Path(pins)
        #: The stack's deepest reach and the room it had (bytes), read when closed
        #: from the firmware's stack painting (given ``static_ram``, its data + bss).
        self.stack: tuple[int, int] | None = None
        argv = [str(harness), str(elf), str(pins), str(start_steps)]
        argv += [str(static_ram)] if static_ram is not None else []
        self._proc = subprocess.Popen(argv,
                                      stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                      text=True)  # fmt: skip
        self.port = ""
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            line = self._proc.stdout.readline()
            if line.startswith("board_sim: pty "):
                self.port = line.split()[-1]
                break
            if not line and self._proc.poll() is not None:
                break
        if not self.port:
            self.close()
            raise BoardSimError(f"the simulated board did not start ({harness} {elf})")

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                rest, _ = self._proc.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                rest, _ = self._proc.communicate()
            for line in rest.splitlines():
                if line.startswith("board_sim: stack "):
                    words = line.split()
                    self.stack = (int(words[2]), int(words[5]))

    def __enter__(self) -> SimulatedBoard:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class PinLog:
    """What the board executed, from its pins: each step's time (s of the board's
    clock) and direction (+1 forward), each servo pulse's start (s) and width (us),
    and the bytes through its UART with their times."""

    step_t: np.ndarray
    step_dir: np.ndarray
    pulses: dict[str, tuple[np.ndarray, np.ndarray]]
    rx: list[tuple[float, int]]  # each byte into UART0: (s, byte)
    tx: list[tuple[float, int]]  # each byte out

    def reply_times(self) -> list[float]:
        """For each command (a line in), the time (s) from its last byte in to the last
        byte of its reply's terminal line (``ok`` or ``error:``) out."""
        ends = [t for t, b in self.rx if b == 0x0A]
        done, line = [], b""
        for t, b in self.tx:
            if b == 0x0A:
                text = line.strip()
                # a numbered reply's terminal line is "ok N<n>*<cs>" or "error:K N<n>*<cs>"
                if text == b"ok" or text.startswith((b"ok ", b"error:")):
                    done.append(t)
                line = b""
            else:
                line += bytes([b])
        out, k = [], 0
        for end in ends:
            while k < len(done) and done[k] < end:
                k += 1
            if k < len(done):
                out.append(done[k] - end)
                k += 1
        return out

    def slide_steps(self, start: int = 0) -> np.ndarray:
        """The slide's position after each step, steps from ``start``."""
        return start + np.cumsum(self.step_dir)


def read_pins(path: Path) -> PinLog:
    """The harness's log (``<cycle> <pin> <level>`` per change) as a PinLog."""
    direction, steps_t, steps_d = 1, [], []
    rx: list[tuple[float, int]] = []
    tx: list[tuple[float, int]] = []
    rising: dict[str, int] = {}
    pulses: dict[str, list[tuple[float, float]]] = {"YAW": [], "PITCH": []}
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if len(parts) != 3 or not parts[0].isdigit():
            continue  # a line cut by the simulation's end
        cycle, pin, level = int(parts[0]), parts[1], parts[2] == "1"
        if pin in ("RX", "TX"):
            (rx if pin == "RX" else tx).append((cycle / CLOCK_HZ, int(parts[2])))
        elif pin == "DIR":
            direction = 1 if level else -1
        elif pin == "STEP" and level:
            steps_t.append(cycle / CLOCK_HZ)
            steps_d.append(direction)
        elif pin in pulses:
            if level:
                rising[pin] = cycle
            elif pin in rising:
                start = rising.pop(pin)
                pulses[pin].append((start / CLOCK_HZ, (cycle - start) * 1e6 / CLOCK_HZ))
    return PinLog(
        np.array(steps_t), np.array(steps_d, int),
        {k: (np.array([p[0] for p in v]), np.array([p[1] for p in v])) for k, v in pulses.items()},
        rx, tx,
    )  # fmt: skip
