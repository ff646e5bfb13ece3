"""``python -m ppf`` runs the ``ppf`` command line."""

import sys

from ppf.cli import main

sys.exit(main())
