"""Small bench scenarios for the tests that run the bench end to end: the TOML a
user would write, built from a few choices (configurations, a loop, trackers)."""

from __future__ import annotations

#: The paper's configurations the small scenarios pick from: slide (m), yaw, pitch (rad).
CONFIGURATIONS = {
    "C1": (0.10, 0.0, 0.0),
    "C2": (0.18, 0.3491, 0.0),
    "C4": (0.10, 0.1745, 0.6109),
}
#: A closed tooltip loop in front of the camera.
LOOP = ((0.10, 0.0, 0.0), (0.14, 0.35, 0.10), (0.06, -0.30, 0.35))


def bench_toml(
    scenario_id: str,
    seed: int,
    frames: int = 3,
    configurations: tuple[str, ...] = ("C1",),
    duration: float = 1.0,
    trackers: tuple[str, ...] = ("ir-pnp",),
) -> str:
    """A bench scenario: ``frames`` per configuration, the loop once in ``duration`` s;
    a tracker given as ``name@fps`` runs at that frame rate."""
    lines = ['kind = "bench"', f'id = "{scenario_id}"', f"seed = {seed}",
             'phases = ["static", "dynamic"]', "", "[static]", f"frames = {frames}"]  # fmt: skip
    for name in configurations:
        slide, yaw, pitch = CONFIGURATIONS[name]
        lines += ["", "[[static.configurations]]", f'name = "{name}"', f"slide = {slide}",
                  f"yaw = {yaw}", f"pitch = {pitch}"]  # fmt: skip
    lines += ["", "[dynamic]", f"duration = {duration}"]
    for slide, yaw, pitch in LOOP:
        lines += [
            "",
            "[[dynamic.waypoints]]",
            f"slide = {slide}",
            f"yaw = {yaw}",
            f"pitch = {pitch}",
        ]
    for t in trackers:
        name, _, fps = t.partition("@")
        lines += ["", "[[trackers]]", f'name = "{name}"'] + ([f"fps = {fps}"] if fps else [])
    return "\n".join(lines) + "\n"
