"""Nothing lost: a run killed in the middle of an ensemble resumes exactly (issue 9, item 4).

A real process is killed with SIGKILL — no cleanup, no ``finally`` — while an
ensemble scene runs: (1) the serial runner itself (``granresp run --workers 1``,
the process that computes the stages), and (2) one worker of the local process
pool (``--workers 2``), whose parent must then stop with a one-line message and
exit code 1. In both cases every cache entry left behind must be valid (atomic
writes), the rerun must complete without recomputing any stage whose entry
existed and without rewriting any of those files, and its results must equal
those of an uninterrupted run.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from granresp.workflow.cache import Cache
from granresp.workflow.planner import plan
from granresp.workflow.runner import run_scene
from granresp.workflow.scene import load_scene
from granresp.workflow.stages import STAGES

pytestmark = pytest.mark.hard

psutil = pytest.importorskip("psutil")

SCENE = """
[scene]
name = "kill"
output = "{out}"
[packings]
n = 64
pressures = [2e-2]
realisations = {reps}
[[loads]]
type = "simple_shear"
[observables]
moduli = true
alpha = {{ bins = 12 }}
"""
REPS = 5


def _scene_file(tmp, name):
    f = Path(tmp) / f"{name}.toml"
    f.write_text(SCENE.format(out=Path(tmp) / name, reps=REPS))
    return f


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Values of an uninterrupted run (in-process, serial)."""
    tmp = tmp_path_factory.mktemp("ref")
    r = run_scene(load_scene(_scene_file(tmp, "ref")), workers=1, quiet=True)
    assert len([n for n, _ in r.executed if n.endswith("/moduli")]) == REPS
    return json.loads(json.dumps(r.results["values"]))


def _start(scene_file, workers):
    env = {**os.environ, "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "granresp.cli", "-q", "run", str(scene_file), "--workers", str(workers)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _wait_for(proc, cache_root, n_done, timeout=120.0):
    """Poll until ``n_done`` moduli entries exist (packings fully finished); return how many there were."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        done = len(list((cache_root / "moduli").glob("*.npz"))) if (cache_root / "moduli").is_dir() else 0
        if done >= n_done:
            return done
        assert proc.poll() is None, f"run ended before it could be killed: {proc.communicate()}"
        time.sleep(0.01)
    proc.kill()
    pytest.fail("the run did not progress in time")


def _snapshot(root):
    """Every file of the cache with what identifies its on-disk version."""
    return {p: (p.stat().st_ino, p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*") if p.is_file()}


def _check_resume(scene_file, snap, reference, rerun_stages):
    sc = load_scene(scene_file)
    P, cache = plan(sc), Cache(sc.output / "cache")
    # what the killed run left is either a valid entry or an ignored temporary, never half an entry
    entries = [p for p in snap if p.suffix == ".npz"]
    assert entries, "nothing was cached before the kill"
    for p in entries:
        kind = p.parent.name
        assert cache.get(kind, p.stem)[0], f"corrupt entry left by the killed run: {p}"
    finished = {p for p in entries}
    n_finished_packings = sum(1 for p in entries if p.parent.name == "moduli")
    assert 0 < n_finished_packings < REPS, "the kill must land in the middle of the ensemble"
    # the rerun computed only what was missing ...
    recomputed = []
    for name in rerun_stages:
        st = P.stages[name]
        if STAGES[st.kind].cached:
            path = cache.path(st.sub, st.key)
            assert path not in finished, f"stage {name} was recomputed although its entry existed"
            recomputed.append(name)
    assert sum(1 for n in recomputed if n.endswith("/moduli")) == REPS - n_finished_packings
    # ... did not rewrite what was there ...
    for p, ident in snap.items():
        if p.suffix == ".npz":
            assert p.exists() and (p.stat().st_ino, p.stat().st_mtime_ns, p.stat().st_size) == ident, p
    # ... and every planned entry now exists
    for st in P.stages.values():
        if STAGES[st.kind].cached:
            assert cache.get(st.sub, st.key)[0], st.name
    res = json.loads((sc.output / "results.json").read_text())
    assert res["values"] == reference
    return res


def test_serial_run_killed_mid_ensemble_resumes_exactly(tmp_path, reference):
    f = _scene_file(tmp_path, "serial")
    root = tmp_path / "serial" / "cache"
    proc = _start(f, workers=1)
    _wait_for(proc, root, 2)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not (tmp_path / "serial" / "results.json").exists()
    snap = _snapshot(root)
    again = run_scene(load_scene(f), workers=1, quiet=True)
    _check_resume(f, snap, reference, [n for n, _ in again.executed])


def test_pool_worker_killed_mid_ensemble_reports_and_resumes(tmp_path, reference):
    f = _scene_file(tmp_path, "pool")
    root = tmp_path / "pool" / "cache"
    proc = _start(f, workers=2)
    _wait_for(proc, root, 1)
    parent = psutil.Process(proc.pid)
    # forked pool workers share the parent's command line (a resource tracker would not)
    workers = [c for c in parent.children() if c.cmdline() == parent.cmdline()]
    assert workers, "no pool worker found"
    os.kill(workers[0].pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, (proc.returncode, err)
    assert "Traceback" not in err, err
    line = [ln for ln in err.splitlines() if ln.startswith("granresp: error:")]
    assert len(line) == 1 and "worker process died" in line[0] and "run the same scene again" in line[0], err
    assert not (tmp_path / "pool" / "results.json").exists()
    snap = _snapshot(root)
    # resume through the command line too, on the pool
    proc = _start(f, workers=2)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    res = json.loads((tmp_path / "pool" / "results.json").read_text())
    _check_resume(f, snap, reference, list(res["provenance"]["run"]["stage_seconds"]))


def test_stale_temporaries_of_killed_writers_are_swept(tmp_path):
    """A writer killed between write and rename leaves ``.<name>.*.tmp``: never read, removed once old."""
    cache = Cache(tmp_path / "cache")
    entry = cache.put("moduli", "e" * 32, {"K": 1.0})
    old = entry.parent / f".{entry.name}.dead.tmp"
    old.write_bytes(b"half an entry")
    os.utime(old, (time.time() - 7200, time.time() - 7200))
    fresh = entry.parent / f".{entry.name}.live.tmp"  # a concurrent writer's, still in progress
    fresh.write_bytes(b"being written")
    assert cache.get("moduli", "e" * 32) == (True, {"K": 1.0})
    assert cache.sweep() == 1
    assert not old.exists() and fresh.exists() and entry.exists()


def test_dask_worker_killed_mid_ensemble_is_retried_and_nothing_recomputed(tmp_path, reference):
    """On a Dask cluster a killed worker's task is rescheduled (the nanny restarts the worker):
    the run completes, with identical results, and rewrites no entry that existed at the kill."""
    distributed = pytest.importorskip("dask.distributed")
    import threading

    f = _scene_file(tmp_path, "dask")
    root = tmp_path / "dask" / "cache"
    box = {}
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())

        def go():
            try:
                box["result"] = run_scene(load_scene(f), scheduler=cluster.scheduler_address, quiet=True)
            except BaseException as exc:  # noqa: BLE001 - reported below
                box["error"] = exc

        t = threading.Thread(target=go)
        t.start()
        t0 = time.monotonic()
        while len(list(root.glob("moduli/*.npz"))) < 1 and time.monotonic() - t0 < 120 and t.is_alive():
            time.sleep(0.01)
        snap = _snapshot(root)
        n_done = len([p for p in snap if p.parent.name == "moduli"])
        os.kill(pids[0], signal.SIGKILL)
        t.join(timeout=300)
    assert not t.is_alive() and "error" not in box, box.get("error")
    assert 0 < n_done < REPS, "the kill must land in the middle of the ensemble"
    for p, ident in snap.items():
        if p.suffix == ".npz":
            assert (p.stat().st_ino, p.stat().st_mtime_ns, p.stat().st_size) == ident, p
    assert json.loads(json.dumps(box["result"].results["values"])) == reference
