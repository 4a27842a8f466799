"""``python -m mrpquad_ctrl ...``: the ``mrpquad`` command line (:mod:`mrpquad_ctrl.cli`)."""

import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while the command line is still being imported
    print("mrpquad: interrupted; no partial output was kept", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
