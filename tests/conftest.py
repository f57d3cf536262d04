from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

# the independent-code reference packings travel with the project (tests/data/README.md)
REFERENCE = Path(__file__).resolve().parent / "data"
REFERENCE_FILES = ("jaxmd_ohern_N64_p1e-2", "jambashbulk_overlap_N64_P1e-2")


def pytest_addoption(parser):
    parser.addoption(
        "--seed-set",
        type=int,
        default=0,
        metavar="K",
        help="run the ensemble tests on seed set K (tests/ensembles.py): what a machine whose "
        "BLAS kernel gives other packings sees",
    )


def pytest_collection_modifyitems(config, items):
    # a test that draws on the packings of a seed set is an ensemble test, whether it asks for
    # ``seed_set`` itself or through a fixture
    for item in items:
        if "seed_set" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.ensemble)


@pytest.fixture(scope="session")
def seed_set(request):
    """The seed set the ``ensemble`` tests draw their packings from (``--seed-set``, default 0)."""
    k = request.config.getoption("--seed-set")
    if k < 0:
        raise pytest.UsageError(f"--seed-set must be >= 0, got {k}")
    return k


@pytest.fixture(scope="session")
def reference_dir():
    """tests/data/, holding every reference file; a missing one fails the test (never a skip)."""
    missing = [
        f"{name}{ext}"
        for name in REFERENCE_FILES
        for ext in (".npz", ".json")
        if not (REFERENCE / f"{name}{ext}").is_file()
    ]
    if missing:
        pytest.fail(f"reference data missing from {REFERENCE}: {', '.join(missing)}")
    return REFERENCE
