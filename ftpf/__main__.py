"""``python -m ftpf``: the command line (see ftpf.cli)."""

import sys

from .cli import main

sys.exit(main())
