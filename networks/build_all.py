"""Run every ``networks/*/build.py``.

From the repository root: ``python networks/build_all.py``.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    failed = []
    for script in sorted(HERE.glob("*/build.py")):
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, str(script)], cwd=HERE.parent)
        print(f"{script.parent.name}: {'ok' if res.returncode == 0 else 'FAILED'} "
              f"({time.perf_counter() - t0:.1f} s)")
        if res.returncode:
            failed.append(script.parent.name)
    if failed:
        print("failed:", ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
