"""The reference-frame convention of a sphere triplet, shared by the models
and the scan-based ground truth; defined once in :mod:`metrics.geometry`."""

from metrics.geometry import frame_from_triplet

__all__ = ["frame_from_triplet"]
