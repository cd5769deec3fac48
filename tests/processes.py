"""The processes of a run and the sockets they listen on, read from /proc (Linux):
what the orphan and open-port tests look at, as ``ps`` and ``ss -ltnp`` would."""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (from /proc: parent ids)."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, ppid in parents.items() if ppid in frontier} - out
        out |= frontier
    return out


def alive(pids: set[int]) -> set[int]:
    """Those of ``pids`` still running (a zombie has ended)."""
    running = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            running.add(p)
    return running


def _address(hex_addr: str) -> str:
    """An address of /proc/net/tcp{,6} (little-endian 32-bit words) as text."""
    raw = bytes.fromhex(hex_addr)
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    address = ipaddress.ip_address(words)
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped:
        return str(address.ipv4_mapped)
    return str(address)


def listeners(pids: set[int]) -> set[tuple[int, str, str, int]]:
    """The TCP sockets in LISTEN that processes ``pids`` hold: (pid, name, address,
    port), each read in the process's own network namespace."""
    found = set()
    for pid in pids:
        try:
            inodes = set()
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                try:
                    target = os.readlink(fd)
                except OSError:  # closed meanwhile (the listing's own fd, for one)
                    continue
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
            name = Path(f"/proc/{pid}/comm").read_text().strip()
            for table in ("tcp", "tcp6"):
                for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
                    fields = line.split()
                    if fields[3] == "0A" and fields[9] in inodes:  # 0A: TCP_LISTEN
                        hex_addr, hex_port = fields[1].split(":")
                        found.add((pid, name, _address(hex_addr), int(hex_port, 16)))
        except OSError:  # the process ended while it was read
            continue
    return found


def is_loopback(address: str) -> bool:
    return ipaddress.ip_address(address).is_loopback
