"""Study: Sensitivity of the life: FORM importance factors and Sobol' indices of ln D at the life.

Runs the report pipeline (DOE, surrogate, physics points, life curves, physics checks) for
this study only and writes its report; see ``bridgelife report`` for all studies at once.

    python -m experiments.study_sensitivity --config experiments/configs/quick.toml --out results/sensitivity
"""

import sys

from experiments.report.scripts import study_main

if __name__ == "__main__":
    sys.exit(study_main("sensitivity", __doc__))
