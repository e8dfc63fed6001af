"""``python -m dgf_mav``: the same entry point as the ``dgf-mav`` script."""
import sys

from dgf_mav.cli.main import main

sys.exit(main())
