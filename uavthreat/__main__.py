"""``python -m uavthreat``: the ``uavthreat`` command."""

import sys

from uavthreat.cli import main

sys.exit(main())
