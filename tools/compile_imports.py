"""Byte-compile what the project imports: import every module of the given packages once,
with .pyc writing on whatever PYTHONDONTWRITEBYTECODE says.

``make demo`` runs it on a venv without torch: cheaper than compiling the whole venv
(compileall, which ``make venv`` runs), and every module a run imports gets its .pyc.
Modules whose dependencies are not installed yet (torch) are skipped.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

sys.dont_write_bytecode = False  # the point of this script (Python still reads .pyc anyway)


def main(packages: list[str]) -> int:
    """Import every module of ``packages``; print the ones skipped for a missing import."""
    skipped = []
    for top in packages:
        pkg = importlib.import_module(top)
        for mod in pkgutil.walk_packages(pkg.__path__, f"{top}."):
            try:
                importlib.import_module(mod.name)
            except ImportError as exc:  # torch before `make venv`; the ctypes kernels
                skipped.append(f"{mod.name} ({exc.name or 'extension'})")
    if skipped and "-v" in sys.argv:
        print("not compiled:", ", ".join(skipped))
    return 0


if __name__ == "__main__":
    sys.exit(main([a for a in sys.argv[1:] if a != "-v"]))
