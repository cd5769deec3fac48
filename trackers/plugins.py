"""Trackers from other packages, through the entry-point group
``tracking_twin.trackers``: each entry names a module (or an object in one)
whose import registers its methods with :func:`trackers.base.register`.

A plugin that fails to import does not stop the shipped trackers: its error is
kept in :data:`PLUGIN_ERRORS` and named where the tracker is asked for.
"""

from __future__ import annotations

from importlib.metadata import entry_points

#: The entry-point group a plugin package declares in its pyproject.toml.
GROUP = "tracking_twin.trackers"

#: Entry-point name -> why it could not be loaded.
PLUGIN_ERRORS: dict[str, str] = {}


def load_plugins() -> None:
    """Import every installed plugin's entry point once (registering its trackers)."""
    for ep in entry_points(group=GROUP):
        try:
            ep.load()
        except Exception as e:  # a broken plugin is named, never fatal to the others
            PLUGIN_ERRORS[ep.name] = f"{ep.value}: {type(e).__name__}: {e}"


def plugin_problems() -> str:
    """The failed plugins in one clause ("" when every plugin loaded)."""
    if not PLUGIN_ERRORS:
        return ""
    return "; plugins that failed to load: " + "; ".join(
        f"{name} ({why})" for name, why in sorted(PLUGIN_ERRORS.items())
    )
