"""Study: Section loss only vs section loss + fatigue-strength reduction vs strength reduction only.

Runs the report pipeline (DOE, surrogate, physics points, life curves, physics checks) for
this study only and writes its report; see ``bridgelife report`` for all studies at once.

    python -m experiments.study_mechanism --config experiments/configs/quick.toml --out results/mechanism
"""

import sys

from experiments.report.scripts import study_main

if __name__ == "__main__":
    sys.exit(study_main("mechanism", __doc__))
