"""The committed validation reports say no more than their data: every row carries its verdict.

What ``validation/report`` holds was made by ``granresp validate`` at some commit; these tests
read the files as a user would and check what every report must satisfy whatever its numbers
(issue 29, "Done when"): each row has a three-valued verdict and a ``box_limited`` flag, no
value lies outside its own interval, a box-limited row is never "reproduced", and no report
prints ``nan``.
"""

import json
import math
import re
from pathlib import Path

import pytest

REPORT = Path(__file__).resolve().parents[2] / "validation" / "report"
CLAIMS = sorted(REPORT.rglob("claims.json")) if REPORT.exists() else []
VERDICTS = {"reproduced", "not reproduced", "undecided"}


@pytest.mark.skipif(not CLAIMS, reason="no committed validation report")
@pytest.mark.parametrize("path", CLAIMS, ids=lambda p: str(p.relative_to(REPORT)))
def test_every_row_has_a_verdict_and_a_value_inside_its_interval(path):
    rows = json.loads(path.read_text())
    assert rows, path
    for r in rows:
        assert r["verdict"] in VERDICTS, r["key"]
        assert isinstance(r["box_limited"], bool), r["key"]
        assert r["why"], r["key"]  # a verdict says why
        if r["box_limited"]:
            assert r["verdict"] == "undecided", r["key"]
        v, ci = r.get("value"), r.get("ci")
        if isinstance(v, (int, float)) and ci and all(isinstance(c, (int, float)) for c in ci):
            assert not any(math.isnan(x) for x in (v, *ci)), r["key"]
            assert ci[0] <= v <= ci[1], (r["key"], v, ci)


@pytest.mark.skipif(not CLAIMS, reason="no committed validation report")
def test_no_report_prints_nan():
    for md in sorted(REPORT.rglob("*.md")):
        assert not re.search(r"\bnan\b", md.read_text(), re.IGNORECASE), md
