"""``python -m eg_ros.run``: scripts/run_experiment.py once set up."""

import sys

from eg_ros.run.session import main

raise SystemExit(main(sys.argv[1:]))
