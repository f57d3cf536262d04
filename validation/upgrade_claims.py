"""Rewrite a ``claims.json`` written before strict JSON (issue 28) in today's format, numbers unchanged.

    python validation/upgrade_claims.py validation/report/claims.json validation/report/scale/claims.json ...

The writers before issue 28 put ``NaN`` (not JSON) where a claim had no interval. This rewrites such a
file through :mod:`granresp.core.jsonio`: an undefined value or interval becomes ``null`` with its
reason (``ci_reason``, ``refusal``/``reason`` as :func:`granresp.validate.report.write_claims` writes
them). It changes no number and no verdict: the rows stay as the code that computed them judged
them until the report is regenerated (a value outside its own interval is refused only by today's
:class:`granresp.validate.statistics.Claim`, when the report is computed again).
"""

from __future__ import annotations

import json
import math
import sys

from granresp.core import jsonio
from granresp.validate.report import NO_CI


def upgrade(row: dict) -> dict:
    fin = lambda x: x is not None and math.isfinite(x)  # noqa: E731
    out = dict(row)
    out.setdefault("refusal", "")
    out.setdefault("reason", "")
    if not fin(out.get("value")) and not out["refusal"]:
        # which of REFUSALS applies is known only to the estimator: the report must be computed again
        raise SystemExit(f"claim {out.get('key')}: no finite value and no refusal; regenerate this report")
    ci = out.get("ci")
    if ci is None or not all(fin(x) for x in ci):
        out["ci"] = None
        out.setdefault("ci_reason", NO_CI)
    return out


def main(paths) -> None:
    for p in paths:
        with open(p) as f:
            rows = json.load(f)  # accepts the NaN tokens of the old writers
        jsonio.write(p, [upgrade(r) for r in rows])
        print(f"rewrote {p} ({len(rows)} claims)")


if __name__ == "__main__":
    main(sys.argv[1:])
