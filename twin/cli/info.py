"""``twin scenarios``, ``twin trackers`` and ``twin view``: what the project ships."""

from __future__ import annotations

import argparse
import os

from twin.cli.common import UsageError


def cmd_scenarios(args: argparse.Namespace) -> int:
    import json
    import tomllib

    from twin.paths import scenarios_dir

    rows = []
    for path in sorted(scenarios_dir().glob("*.toml")):
        raw = tomllib.loads(path.read_text())
        rows.append({"name": path.stem, "kind": raw.get("kind", "render"),
                     "description": raw.get("description", ""), "path": str(path)})  # fmt: skip
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        print(f"{r['name']:<24} {r['kind']:<9} {r['description']}")
    return 0


def cmd_trackers(args: argparse.Namespace) -> int:
    """List the registered tracking methods with their tool, streams and settings."""
    import json

    import trackers  # noqa: F401  (registers the methods)
    from trackers.base import REGISTRY, settings
    from twin.config import plain_values

    if args.json:
        print(json.dumps([
            {"name": name, "description": e.description, "tool": e.tool,
             "streams": list(e.streams), "settings": plain_values(settings(e.config()))}
            for name, e in sorted(REGISTRY.items())
        ], indent=1))  # fmt: skip
        return 0
    for name in sorted(REGISTRY):
        entry = REGISTRY[name]
        streams = ", ".join(entry.streams) or "(a pose log)"
        print(f"{name}: {entry.description}")
        print(f"  tool {entry.tool}; streams {streams}")
        for key, value in settings(entry.config()).items():
            print(f"  {key} = {value!r}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError(
            "twin view needs a display and none is set (DISPLAY, WAYLAND_DISPLAY); "
            "use `twin render` for headless frames"
        )
    import mujoco.viewer  # noqa: I001

    from twin.sim.rig import SimRig  # first: twin.sim chooses MUJOCO_GL

    rig = SimRig(args.tool)
    mujoco.viewer.launch(rig.model, rig.data)
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    from twin.tools import tool_names

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    p.set_defaults(func=cmd_scenarios)
    p = sub.add_parser("trackers", help="list the tracking methods and their settings")
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    p.set_defaults(func=cmd_trackers)
    p = sub.add_parser("view", help="open MuJoCo's viewer on the rig (needs a display)")
    p.add_argument("--tool", default="active", choices=tool_names(), help="tool to mount")
    p.set_defaults(func=cmd_view)
