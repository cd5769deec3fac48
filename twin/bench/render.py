"""``twin render``: a scenario's configurations rendered to BOP scene folders."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from twin.bench.bop import BopDatasetWriter, BopStreamWriter
from twin.scenario import Scenario
from twin.sim.backend import SimSetup, build_sim


def render_scenario(
    scenario: Scenario,
    out: Path,
    backend: SimSetup | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    fmt: str = "streams",
    provenance: dict | None = None,
) -> int:
    """Render ``scenario.frames`` frames per configuration into ``out``; returns the count.

    ``fmt`` "streams": a BOP scene folder per stream, image ids over all
    configurations in order; "bop": a BOP dataset, a scene per configuration.
    On an interruption the JSON files still describe every image written so far.
    """
    if fmt == "bop":
        return _render_dataset(scenario, out, backend or build_sim(scenario), progress,
                               provenance or {})  # fmt: skip
    sim = backend or build_sim(scenario)
    camera, rig = sim.camera, sim.rig
    writers = {
        s: BopStreamWriter(out, s, rig.intrinsics[s], camera.depth_scale) for s in camera.streams
    }
    image_id = 0
    try:
        with camera:
            for config in scenario.configurations:
                sim.arm.move_to(config.q)
                for k in range(scenario.frames):
                    frames = camera.read()
                    for s, w in writers.items():
                        w.add(
                            image_id,
                            frames.image(s),
                            rig.ground_truth(s),
                            frames.timestamp,
                            config.name,
                        )
                    image_id += 1
                    if progress:
                        progress(config.name, k + 1, scenario.frames)
    finally:
        for w in writers.values():
            w.close()
    return image_id


def _render_dataset(scenario, out, sim, progress, provenance) -> int:
    camera, rig = sim.camera, sim.rig
    writer = BopDatasetWriter(out, rig, camera.streams, camera.depth_scale)
    count = 0
    try:
        with camera:
            for scene_id, config in enumerate(scenario.configurations, start=1):
                sim.arm.move_to(config.q)
                writer.begin_scene(scene_id, config.name)
                for k in range(scenario.frames):
                    frames = camera.read()
                    writer.add(k, frames, frames.timestamp)
                    count += 1
                    if progress:
                        progress(config.name, k + 1, scenario.frames)
    finally:
        writer.close({**provenance, "scenario": scenario.id, "seed": scenario.seed,
                      "frames_per_scene": scenario.frames, "framesets": count,
                      "scenes": {f"{i:06d}": c.name for i, c in
                                 enumerate(scenario.configurations, start=1)}})  # fmt: skip
    return count
