"""`python -m grasp`: the `grasp` command (what its entry point, grasp.launch, starts once
its process environment is set)."""

import sys

from grasp.cli import main

sys.exit(main())
