"""`python3 -m hybridgi ...`: the same as the `hybridgi` command."""
import sys

from .cli import main

sys.exit(main())
