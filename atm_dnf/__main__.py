"""``python -m atm_dnf`` runs the command line."""

import sys

from atm_dnf.cli.main import main

sys.exit(main())
