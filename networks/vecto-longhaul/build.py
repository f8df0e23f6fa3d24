"""Build the `vecto-longhaul` scenario: one road reproducing VECTO LongHaul.vdri.

Run from the repository root: ``python networks/vecto-longhaul/build.py``.
See networks/_vecto.py for the method and README.md for the result.
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import _vecto  # noqa: E402

if __name__ == "__main__":
    _vecto.build("vecto-longhaul", "LongHaul.vdri", HERE, "Long-haul (VECTO)")
