"""Study: Miner's rule vs Chaboche-Lesne continuum damage, with and without corrosion.

Runs the report pipeline (DOE, surrogate, physics points, life curves, physics checks) for
this study only and writes its report; see ``bridgelife report`` for all studies at once.

    python -m experiments.study_damage --config experiments/configs/quick.toml --out results/damage
"""

import sys

from experiments.report.scripts import study_main

if __name__ == "__main__":
    sys.exit(study_main("damage", __doc__))
