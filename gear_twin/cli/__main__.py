"""``python -m gear_twin.cli``: the ``gear-twin`` command line."""
import sys

from gear_twin.cli.main import main

sys.exit(main())
