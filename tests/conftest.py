from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"


def triangular_crystal(nx=6, ny=6, a=0.98, radius=0.5, law="overlap", alpha=2.0, jitter=0.0, seed=0):
    """Triangular crystal of spacing ``a`` in a commensurate rectangular cell."""
    assert ny % 2 == 0
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    x = a * (ix + 0.5 * (iy % 2)) + 0.25 * a
    y = a * np.sqrt(3) / 2 * iy + 0.1 * a
    pos = np.column_stack([x.ravel(), y.ravel()])
    if jitter:
        pos = pos + jitter * np.random.default_rng(seed).standard_normal(pos.shape)
    import granresp

    return granresp.Packing(positions=pos, radii=np.full(len(pos), radius), box=(nx * a, ny * a * np.sqrt(3) / 2),
                            law=law, alpha=alpha)


@pytest.fixture(scope="session")
def reference_dir():
    if not REFERENCE.is_dir():
        pytest.skip(f"reference packings not found at {REFERENCE}")
    return REFERENCE
