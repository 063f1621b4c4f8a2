"""``python -m focalgrid.cli ...``: the same as the ``focalgrid`` command."""

import sys

from . import main

sys.exit(main())
