"""`python -m v2f.cli`: the `v2f` command."""

import sys

from v2f.cli import main

sys.exit(main())
