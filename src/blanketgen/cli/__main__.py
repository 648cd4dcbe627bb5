"""``python -m blanketgen.cli`` = the ``blanketgen`` console script."""

import sys

from blanketgen.cli import main

sys.exit(main())
