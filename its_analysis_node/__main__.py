"""`python -m its_analysis_node`: the analysis node (same as `its analysis`)."""

import sys

from .node import main

sys.exit(main())
