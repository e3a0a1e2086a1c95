"""Entry point of ``python -m flexjoint_mj.reproduce`` (see :mod:`.cli`)."""

import sys

from flexjoint_mj.reproduce.cli import main

sys.exit(main())
