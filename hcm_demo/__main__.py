"""``python -m hcm_demo``: see :mod:`hcm_demo.demo`."""

import sys

from hcm_demo.demo import main

sys.exit(main())
