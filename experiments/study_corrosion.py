"""Study: Corrosion environments: none, and carbon / weathering steel in rural, urban and marine air.

Runs the report pipeline (DOE, surrogate, physics points, life curves, physics checks) for
this study only and writes its report; see ``bridgelife report`` for all studies at once.

    python -m experiments.study_corrosion --config experiments/configs/quick.toml --out results/corrosion
"""

import sys

from experiments.report.scripts import study_main

if __name__ == "__main__":
    sys.exit(study_main("corrosion", __doc__))
