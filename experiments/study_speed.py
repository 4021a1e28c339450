"""Study: S_re, N_c and D_p against speed for each road class, truck type and lane (surrogate lines, physics points).

Runs the report pipeline (DOE, surrogate, physics points, life curves, physics checks) for
this study only and writes its report; see ``bridgelife report`` for all studies at once.

    python -m experiments.study_speed --config experiments/configs/quick.toml --out results/speed
"""

import sys

from experiments.report.scripts import study_main

if __name__ == "__main__":
    sys.exit(study_main("speed", __doc__))
