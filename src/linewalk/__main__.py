"""``python -m linewalk``: the command line, as the ``linewalk`` script runs it."""

import sys

from linewalk.edge.cli.main import main

sys.exit(main())
