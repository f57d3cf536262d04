"""Box tests: is a length a property of the packing, or set by its box (the clamp, the periodic cell)?

A length measured at the same pressure in two boxes of reach ``R_s < R_l`` (clamp radius or half
the cell, in <d>; both ∝ √N) is a property of the packing there when the ratio ``ℓ_l / ℓ_s`` is
consistent with 1 **and** excludes ``(R_l / R_s)^k`` — the ratio if the quantity scaled with the box
(``k = 1`` for a length, 2 for the plateau of h r²/A, which goes as a length squared) — at 95%
(bootstrap over realisations of both sizes): the test row's verdict (:func:`box_claim`) is then
"reproduced". A test that cannot tell the two apart does not clear the length.

Each passing test shows that a fraction ``f = ℓ_s^(1/k) / R_s`` of the reach is free of the box,
each failing one (``1`` excluded) that its ``f`` is not. The **box-free fraction** ``f*`` is the
largest passing ``f``, kept below the smallest failing one (0 where no test passes): a measured
number, not a guess. A length is box-free (:func:`box_status`) at

* a pressure whose test passes: both sizes (of three or more sizes, each is tested against the next
  larger one, and a size is cleared by a passing test it is in, unless another it is in fails);
* any other pressure (one size, or a failing or undecided test): where ``ℓ^(1/k)/R < f*``.

A censored value (a bound, not a measurement: a peak at its window's edge) is never box-free.
Exponents are then fitted over the box-free pressures only (:func:`granresp.validate.scale_analysis`).
Pure functions of per-(N, p) ensemble dicts (each with a ``delta_z`` array, one entry per
realisation) and an estimator ``length(e, idx) -> float`` of the realisations ``idx``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .statistics import Claim, anchored, bootstrap, refused

__all__ = ["BoxTest", "box_ratio", "box_claim", "box_status", "BoxStatus"]


@dataclass(frozen=True)
class BoxTest:
    """One box test at one pressure: the ratio of the two sizes' values and its verdict."""

    p: float
    n_small: int
    n_large: int
    claim: Claim
    fraction: float  # ℓ_s^(1/k) / R_s of the smaller box (all realisations)

    @property
    def free(self) -> bool:
        return self.claim.verdict == "reproduced"

    @property
    def failed(self) -> bool:
        return self.claim.verdict == "not reproduced"


def box_ratio(small, large, length, B, seed=0) -> tuple:
    """``(ratio, ci, n_finite)``: ``length(large) / length(small)`` and its 95% bootstrap interval
    (the realisations of each size resampled independently)."""
    gs, gl = len(small["delta_z"]), len(large["delta_z"])

    def stat(idx):
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(length(large, idx[1]) / length(small, idx[0]))

    return bootstrap([gs, gl], stat, B, seed)


def box_claim(key, what, small, large, length, reach, B, power=1, censored=False) -> Claim:
    """The box test of one pressure as a claim: accepted 1, alternative the box's own scaling."""
    box = (reach(large) / reach(small)) ** power
    crit = anchored({"a property of the packing": 1.0, "set by the box": float(box)})
    used = f"N = {small['n']} and {large['n']}; {len(small['delta_z'])} and {len(large['delta_z'])} realisations"
    if censored:
        return refused(key, what, "1 (a length of the packing)", crit, used, "censored", box_limited=True)
    v, ci, ns = box_ratio(small, large, length, B)
    why = "" if np.isfinite(v) and v > 0 else ("undefined_length" if not np.isfinite(v) else "nonpositive")
    return Claim(
        key,
        what,
        "1 (a length of the packing)",
        v,
        ci,
        crit,
        used,
        f"ratio if it scaled with the box: (R_large/R_small)^{power} = {box:.3g}",
        ns,
        refusal=why,
    )


@dataclass(frozen=True)
class BoxStatus:
    """The box tests of one length over pressures and what they clear."""

    tests: tuple  # BoxTest, one per pair of consecutive sizes at each pressure
    f_star: float  # the box-free fraction of the reach (0: none measured)
    limited: dict  # (n, p) -> bool: the length there is set by the box (or censored)
    why: dict  # (n, p) -> str: the reason, in words

    def free_pressures(self, n) -> list:
        return sorted(p for (m, p), lim in self.limited.items() if m == n and not lim)

    def limited_pressures(self, n) -> list:
        return sorted(p for (m, p), lim in self.limited.items() if m == n and lim)


def box_status(ens, length, reach, B, name, what, power=1, censored=lambda e: False) -> BoxStatus:
    """Box tests of one length at every pressure measured at two or more sizes, and the status of each (N, p).

    At a pressure measured at several sizes each is tested against the next larger one; a size is
    box-free there when a test it is in passes and none fails (else by the box-free fraction).

    Parameters
    ----------
    ens : dict
        ``(n, p) -> e`` (``e["delta_z"]``: per-realisation array; ``e["n"]``: particles).
    length : callable
        ``length(e, idx) -> float``, the estimator on realisations ``idx`` (<d>, or <d>^power).
    reach : callable
        ``reach(e) -> float``: the box's reach (clamp radius or half the cell, <d>).
    name, what : str
        The key stem and the words of the test rows.
    power : int
        The quantity goes as a length to this power.
    censored : callable
        ``censored(e) -> bool``: the full-sample value is a bound (never box-free).
    """
    value = {k: length(e, np.arange(len(e["delta_z"]))) for k, e in ens.items()}
    frac = {k: (v ** (1.0 / power) / reach(ens[k]) if np.isfinite(v) and v > 0 else np.nan) for k, v in value.items()}
    by_p = {}
    for n, p in ens:
        by_p.setdefault(p, []).append(n)
    tests = []
    for p in sorted(by_p, reverse=True):
        ns = sorted(by_p[p])
        for a, b in zip(ns[:-1], ns[1:]):  # each size against the next larger one
            s, lg = ens[(a, p)], ens[(b, p)]
            key = f"{name}_box_p{p:.0e}" + ("" if a == ns[0] else f"_N{b}")
            c = box_claim(
                key,
                f"{what}: N = {b} over N = {a} at p = {p:.0e}",
                s,
                lg,
                length,
                reach,
                B,
                power,
                censored(s) or censored(lg),
            )
            tests.append(BoxTest(p, a, b, c, frac[(a, p)]))
    passed = [t.fraction for t in tests if t.free and np.isfinite(t.fraction)]
    failed = [t.fraction for t in tests if t.failed and np.isfinite(t.fraction)]
    f_star = max(passed) if passed else 0.0
    if failed and f_star >= min(failed):
        f_star = min(failed)
    limited, why = {}, {}
    for k, e in ens.items():
        n, p = k
        mine = [t for t in tests if t.p == p and n in (t.n_small, t.n_large)]
        agree = [t for t in mine if t.free]
        if censored(e) or not np.isfinite(frac[k]):
            limited[k], why[k] = True, "a bound, not a measurement (censored or undefined)"
        elif agree and not any(t.failed for t in mine):
            t = agree[-1]
            limited[k], why[k] = False, f"the sizes N = {t.n_small} and {t.n_large} agree at p = {p:.0e}"
        elif frac[k] < f_star:
            limited[k], why[k] = False, f"ℓ/R = {frac[k]:.2f} below the box-free fraction {f_star:.2f}"
        else:
            verdicts = "; ".join(f"N = {t.n_large} over {t.n_small}: {t.claim.verdict}" for t in mine)
            limited[k], why[k] = (
                True,
                f"ℓ/R = {frac[k]:.2f}, not below the box-free fraction {f_star:.2f}"
                + (f" (box test at p = {p:.0e}: {verdicts})" if mine else ""),
            )
    return BoxStatus(tuple(tests), float(f_star), limited, why)
