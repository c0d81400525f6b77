"""``python -m pendlab_grader.public_cases``: see :mod:`pendlab_grader.public_cases`."""

import sys

from . import main

sys.exit(main())
