"""Imported first by the benchmark scripts named like the packages they
measure (metrics.py, trackers.py): takes this folder off ``sys.path`` so that
``import metrics`` finds the package, not the script."""

import sys
from pathlib import Path

_here = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
