"""`python -m its_sim_node SCENE`: the simulation node (same as `its sim SCENE`)."""

import sys

from .ros.node import main

sys.exit(main())
