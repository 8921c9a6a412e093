"""``python -m torsim ARGS``: the torsim command line (the same as the ``torsim`` binary)."""

import sys

from . import main

sys.exit(main())
