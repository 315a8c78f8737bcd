"""``python -m linewalk``: the command line, as the ``linewalk`` script runs it."""

import sys

from linewalk.cli import main

sys.exit(main())
