"""``python -m lfjc_opt`` runs the command line."""

import sys

from lfjc_opt.cli.main import main

sys.exit(main())
