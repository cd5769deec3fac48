"""``python -m twin``: the ``twin`` command (from a checkout that is not installed,
one line saying how to install it)."""

import sys

from twin.cli import main

sys.exit(main())
