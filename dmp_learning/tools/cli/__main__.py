"""``python -m dmp_learning.tools.cli``: the ``dmp-learning`` command."""
import sys

from . import main

sys.exit(main())
