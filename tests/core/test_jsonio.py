"""granresp writes JSON one way, strictly: a NaN or an infinity is refused, never written (issue 28)."""

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import granresp
from granresp.core import jsonio
from granresp.core.errors import GranrespError


@pytest.mark.parametrize(
    "obj, where",
    [
        ({"a": {"b": [1.0, float("nan")]}}, "a.b[1]"),
        ({"K": np.float64("inf")}, "K"),
        ({"x": np.array([0.0, np.nan])}, "x[1]"),
        ([{"r": -float("inf")}], "[0].r"),
    ],
)
def test_a_non_finite_number_is_refused_naming_where(obj, where, tmp_path):
    with pytest.raises(jsonio.NonFiniteJSONError) as exc:
        jsonio.dumps(obj)
    assert where in str(exc.value) and isinstance(exc.value, GranrespError)
    f = tmp_path / "out.json"
    with pytest.raises(jsonio.NonFiniteJSONError):
        jsonio.write(f, obj)
    assert not f.exists()  # nothing half-written


def test_numbers_and_undefined_values_round_trip():
    obj = {"a": np.float32(1.5), "n": np.int64(3), "v": np.arange(3.0), "p": Path("x/y"), "u": jsonio.undefined("why")}
    back = json.loads(jsonio.dumps(obj))
    assert back == {"a": 1.5, "n": 3, "v": [0.0, 1.0, 2.0], "p": "x/y", "u": {"value": None, "reason": "why"}}
    assert jsonio.nulled({"relative_residual": np.inf, "z": 4.1}) == {
        "relative_residual": None,
        "relative_residual_reason": jsonio.SUMMARY_REASONS["relative_residual"],
        "z": 4.1,
    }


#: json.dumps calls that are not files or printouts (hashing, the cache codec's own strict encoder)
NOT_WRITERS = {
    ("granresp/workflow/costs.py", 2): "hashes a stage's parameters into a cost-model identity",
    ("granresp/workflow/cache.py", 1): "hashes a stage's parameters into its cache key",
    ("granresp/workflow/codec.py", 1): "the cache codec: allow_nan=False, non-finite floats encoded as strings",
    ("granresp/core/jsonio.py", 1): "the writer itself",
}


def test_every_json_writer_goes_through_jsonio():
    root = Path(granresp.__file__).parent
    found = {}
    for f in sorted(root.rglob("*.py")):
        calls = [
            n
            for n in ast.walk(ast.parse(f.read_text()))
            if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Attribute)
            and n.func.attr in ("dump", "dumps")
            and isinstance(n.func.value, ast.Name)
            and n.func.value.id == "json"
        ]
        if calls:
            found[f.relative_to(root.parent).as_posix()] = len(calls)
    extra = {k: v for k, v in found.items() if (k, v) not in NOT_WRITERS}
    assert not extra, f"json.dump(s) outside granresp.core.jsonio (use jsonio.dumps / jsonio.write): {extra}"
