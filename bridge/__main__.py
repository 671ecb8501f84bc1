"""``python -m bridge``: the ``channel-bridge`` command."""

import sys

from bridge.cli import main

sys.exit(main())
