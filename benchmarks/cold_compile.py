"""Cold compilation of the kernels: the first calls after install, with an empty numba cache.

Run from the repository root::

    python benchmarks/cold_compile.py [--against TREE] [--rounds 1]

Each round starts a fresh process per tree with its own empty ``NUMBA_CACHE_DIR`` and one
numba thread (compilation is single-threaded anyway) and times

* the imports of :mod:`vehicle_model`,
* the first ``simulate_many_records`` of 40 configurations of each of
  ``conventional-40t-vecto``, ``bev-40t`` and ``hybrid-80t`` on the shipped UrbanDelivery
  cycle (this compiles every block variant of the batch kernel: they are one function),
* the first ``simulate()`` of one truck with its trace (the one-vehicle kernel),

then the same calls again in a second fresh process on the now warm cache. A kernel change
that duplicates code in every block variant shows here first (the traction-only phase C
once doubled the batch kernels' cold compilation: docs/performance.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
root = sys.argv[1]
sys.path.insert(0, root)
t0 = time.perf_counter()
import vehicle_model
assert vehicle_model.__file__.startswith(root), vehicle_model.__file__
from vehicle_model import OperatingCycle, load_preset, simulate
from vehicle_model.simulate import simulate_many_records
c = OperatingCycle.from_vdri(root + '/vehicle_model/data/vecto/UrbanDelivery.vdri')
vs = [load_preset(p) for p in ('conventional-40t-vecto', 'bev-40t', 'hybrid-80t')]
t1 = time.perf_counter()
for v in vs:
    simulate_many_records([v] * 40, c)
t2 = time.perf_counter()
simulate(vs[1], c)
t3 = time.perf_counter()
print(json.dumps({"imports": t1 - t0, "batch": t2 - t1, "one": t3 - t2}))
"""


def _time(tree: Path, cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", CHILD, str(tree)], capture_output=True, text=True,
                       env=env, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", type=Path, help="another tree (a git worktree) timed in the same rounds")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args(argv)
    trees = {"this": ROOT}
    if args.against is not None:
        trees["other"] = args.against.resolve()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}; "
          f"{args.rounds} round(s), fresh processes, one numba thread")
    print(f"{'tree':8} {'cache':5} {'imports s':>10} {'first batch calls s':>20} {'first simulate() s':>19}")
    for _ in range(args.rounds):
        for label, tree in trees.items():
            with tempfile.TemporaryDirectory(prefix="cold-") as d:
                for state in ("cold", "warm"):
                    t = _time(tree, Path(d))
                    print(f"{label:8} {state:5} {t['imports']:10.2f} {t['batch']:20.1f} {t['one']:19.2f}",
                          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
