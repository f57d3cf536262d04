"""Claims of the validation report: a value, its 95% bootstrap interval and a pass/fail verdict.

Every claim is a statistic of an ensemble grouped by pressure: ``groups`` is
one integer count per pressure (the number of realisations there), and a
statistic is a function of one index array per pressure (which realisations
to use). :func:`bootstrap` resamples the realisations of every pressure
independently, with replacement, and takes percentiles of the statistic —
the "bootstrap over realisations" of the report. Pure functions; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..response.rings import loglog_slope

__all__ = [
    "Claim",
    "REFUSALS",
    "refused",
    "bootstrap",
    "loglog_slope",
    "check_within",
    "check_range",
    "ANCHORS",
    "ANCHORED",
    "anchor_verdict",
]

#: the two anchors of every length exponent: the paper's ℓ* ~ 1/Δz (Ellenbroek et al. 2006) and
#: Lerner, DeGiuli, Düring & Wyart's ℓ_c ~ Δz^-1/2 (Soft Matter 2014)
ANCHORS = {"paper": -1.0, "Lerner et al.": -0.5}

#: the report's claims that measure a length's scaling, and the anchors each is judged against
ANCHORED = {
    "lstar_exp": ANCHORS,
    "ring_plateau_exp": {"paper (ℓ*²)": -2.0, "Lerner et al. (ℓ_c²)": -1.0},
    "ring_collapse_exp": {"paper (r Δz)": 1.0, "Lerner et al. (r Δz^1/2)": 0.5},
}


#: why an estimator gives no number — a closed list; a claim's ``refusal`` is one of its keys, and
#: ``claims.json`` and the reports carry it (value ``null`` / "—") with the reason in words
REFUSALS = {
    "few_points": "fewer than two pressures (or sizes) with a finite value to fit",
    "nonpositive": "a value ≤ 0 where the estimator takes its logarithm",
    "no_overlap": "no exponent at which every neighbouring pair of curves overlaps by a factor e",
    "undefined_length": "the length is undefined at some pressure (no peak or half-rise inside its window)",
    "depends_on_refused": "it is built on a row that was refused",
    "outside_interval": "the point estimate lies outside its own 95% bootstrap interval (a biased estimator "
    "at this sample size)",
}


@dataclass(frozen=True)
class Claim:
    """One row of the claims table.

    Attributes
    ----------
    key : str
        Short identifier (``"K_exp_global"``), stable across runs.
    what : str
        The claim in words, with its formula.
    paper : str
        The paper's value (or theory) as printed.
    value : float
        Ours (point estimate on all realisations).
    ci : (2,) float
        95% bootstrap interval over realisations (percentiles 2.5, 97.5).
    tolerance : str
        The pass criterion in words.
    passed : bool
    used : str
        N, pressures and realisations that entered.
    note : str
        Anything the reader must know (fit range, failures, caveats).
    samples : int
        Bootstrap resamples with a finite statistic.
    figure : str
        Optional figure name attached to the claim (default ``""``; not written to ``claims.json``).
    refusal : str
        ``""``, or the key in :data:`REFUSALS` of why there is no number (then ``value`` is NaN and
        ``passed`` False). A claim without a refusal has a finite value, inside its interval where it
        has one (``ci`` ``(nan, nan)``: none by construction, e.g. a count or a largest deviation):
        a NaN value without a reason is a ``ValueError``, and a value outside its own interval is
        refused as ``"outside_interval"`` (the estimate kept in the note).
    """

    key: str
    what: str
    paper: str
    value: float
    ci: tuple
    tolerance: str
    passed: bool
    used: str
    note: str = ""
    samples: int = 0
    figure: str = field(default="")
    refusal: str = ""

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen: normalised once, here
        set_("value", float(self.value))
        set_("ci", tuple(float(x) for x in self.ci))
        if self.refusal:
            if self.refusal not in REFUSALS:
                raise ValueError(f"claim {self.key}: refusal {self.refusal!r} is not one of {', '.join(REFUSALS)}")
            set_("value", float("nan"))
            set_("passed", False)
            return
        if not np.isfinite(self.value):
            raise ValueError(f"claim {self.key}: value {self.value} without a refusal (one of {', '.join(REFUSALS)})")
        lo, hi = self.ci
        if np.isfinite(lo) and np.isfinite(hi) and not lo <= self.value <= hi:
            note = f"point estimate {self.value:.4g} outside its 95% interval [{lo:.4g}, {hi:.4g}]"
            set_("note", f"{self.note}; {note}" if self.note else note)
            set_("refusal", "outside_interval")
            set_("value", float("nan"))
            set_("passed", False)
        else:
            set_("passed", bool(self.passed))

    @property
    def reason(self) -> str:
        """Why there is no number, in words (``""`` for a claim with one)."""
        return REFUSALS.get(self.refusal, "")


def refused(key, what, paper, tolerance, used, why, note="", samples=0) -> Claim:
    """A claim with no number: ``why`` is a key of :data:`REFUSALS`."""
    nan = float("nan")
    return Claim(key, what, paper, nan, (nan, nan), tolerance, False, used, note, samples, refusal=why)


def bootstrap(groups, statistic, n_boot: int = 200, seed: int = 0):
    """Point estimate and 95% percentile interval of ``statistic`` over realisations.

    Parameters
    ----------
    groups : sequence of int
        Realisations per pressure (each >= 1).
    statistic : callable
        ``statistic(list of index arrays, one per pressure) -> float``.
    n_boot : int
        Resamples; each draws, for every pressure independently, as many
        realisations as it has, with replacement.
    seed : int
        Seed of the resampling (the same seed gives the same interval).

    Returns
    -------
    value : float
        ``statistic`` on all realisations.
    ci : (float, float)
        2.5 and 97.5 percentiles of the finite resampled statistics (NaN, NaN
        if fewer than two are finite — e.g. one realisation per pressure
        still gives an interval of zero width, which is reported as such).
    n_finite : int
        Resamples with a finite statistic.
    """
    groups = [int(g) for g in groups]
    if not groups or min(groups) < 1:
        raise ValueError(f"every pressure needs at least one realisation, got counts {groups}")
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    value = float(statistic([np.arange(g) for g in groups]))
    rng = np.random.default_rng(seed)
    s = np.array([statistic([rng.integers(0, g, g) for g in groups]) for _ in range(n_boot)], float)
    s = s[np.isfinite(s)]
    if len(s) < 2:
        return value, (float("nan"), float("nan")), len(s)
    lo, hi = np.percentile(s, [2.5, 97.5])
    return value, (float(lo), float(hi)), len(s)


def check_within(value, ref, tol) -> bool:
    """``|value - ref| <= tol`` (False for a non-finite value)."""
    return bool(np.isfinite(value) and abs(value - ref) <= tol)


def check_range(value, lo=-np.inf, hi=np.inf) -> bool:
    """``lo <= value <= hi`` (False for a non-finite value)."""
    return bool(np.isfinite(value) and lo <= value <= hi)


def anchor_verdict(ci, anchors=None) -> str:
    """Which anchor exponents the 95% interval ``ci`` excludes, in words ("" without a finite interval)."""
    anchors = ANCHORS if anchors is None else anchors
    lo, hi = ci
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "no interval"
    inside = [f"{k} ({v:g})" for k, v in anchors.items() if lo <= v <= hi]
    outside = [f"{k} ({v:g})" for k, v in anchors.items() if not lo <= v <= hi]
    if inside and outside:
        return f"excludes {', '.join(outside)}; consistent with {', '.join(inside)}"
    if inside:
        return f"cannot tell: consistent with {', '.join(inside)}"
    return f"excludes every anchor: {', '.join(outside)}"
