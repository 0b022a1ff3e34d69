"""Registers the estimators that ship with twomass (imported once by ``registry``).

Each family registers its own names: ``neural`` (nn_ff, nn_cf, nn_ff_opt, linear) and
``observers`` (kalman, luenberger).
"""

from __future__ import annotations

import importlib

for _family in ("twomass_estimators.neural.register", "twomass_estimators.observers.register"):
    try:
        importlib.import_module(_family)
    except ModuleNotFoundError as exc:
        if exc.name is None or not _family.startswith(exc.name):
            raise
