"""``python -m mrpquad_ctrl ...``: the ``mrpquad`` command line (:mod:`mrpquad_ctrl.cli`)."""

import sys

from .cli import main

sys.exit(main())
