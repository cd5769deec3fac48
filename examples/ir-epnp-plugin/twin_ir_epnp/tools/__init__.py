"""The plugin's tools: each folder with a ``tool.toml`` and a ``tool.xml`` is a
tool, found through the entry-point group ``tracking_twin.tools``."""
