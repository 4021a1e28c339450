"""``make mutants`` (tools/mutants.py) applies each deliberate bug by replacing a snippet of
the source: when the code is rewritten, a snippet can vanish and the mutant cannot run. Its
list is checked here, in every test run, so that such drift fails CI instead of the next
mutation run (four kernel snippets and two road ones had drifted)."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import mutants  # noqa: E402


def test_every_mutant_snippet_occurs_once_and_its_tests_exist():
    mutants.check_list(ROOT)  # raises SystemExit naming the first mutant that cannot apply
    assert len(mutants.MUTANTS) > 20
