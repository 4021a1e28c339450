"""Study: The road's condition over the life (Paterson roughness, renovations) and its effect on beta(t) and the fatigue life.

Runs the report pipeline (DOE, surrogate, physics points, life curves, physics checks) for
this study only and writes its report; see ``bridgelife report`` for all studies at once.

    python -m experiments.study_road --config experiments/configs/quick.toml --out results/road
"""

import sys

from experiments.report.scripts import study_main

if __name__ == "__main__":
    sys.exit(study_main("road", __doc__))
