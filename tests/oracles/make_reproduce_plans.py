"""Write ``reproduce_plans.json.gz`` (the frozen plans of tests/test_reproduce_plans.py) from the installed
smoothpolicy: ``PYTHONPATH=<src of the version to freeze> python tests/oracles/make_reproduce_plans.py``.
Run from a folder other than the repository's so that the default ``runs/reproduce`` roots stay relative."""

import gzip
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from test_reproduce_plans import ORACLE_FILE, all_plans  # noqa: E402

plans = all_plans()
ORACLE_FILE.write_bytes(gzip.compress(json.dumps(plans, sort_keys=True, indent=0).encode(), mtime=0))
print(f"{len(plans)} plans, {sum(map(len, plans.values()))} steps -> {ORACLE_FILE}")
