"""`python -m its_analysis_node`: the analysis node (same as `its analysis`)."""

import sys

from .nodes.analysis import main

sys.exit(main())
