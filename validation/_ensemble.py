"""Cached Hertz ensembles shared by the validation scripts (packings as .npz in the output folder)."""

from __future__ import annotations

from pathlib import Path


def cached_ensemble(out, n: int, pressure: float, realisations: int) -> list:
    """Seeds ``0 .. realisations-1`` at ``pressure``: loaded from ``out`` or jammed and saved there."""
    import granresp

    pks = []
    for s in range(realisations):
        f = Path(out) / f"hertz_N{n}_p{pressure:.0e}_s{s}.npz"
        if f.exists():
            pks.append(granresp.Packing.load(f))
        else:
            pks.append(granresp.jam(n, pressure, law="hertz", seed=s))
            pks[-1].save(f)
    return pks
