"""Entries of nn_ff, nn_cf, nn_ff_opt, linear, the robust nets and nn_plus; one file per target.

``preset`` picks the shipped set trained on that measurement preset (``ideal`` uses
``clean``'s: the same ideal sensors); ``model`` overrides it with a folder holding
``<name>_w2.json`` and ``<name>_ms.json``, or with ``W2FILE,MSFILE``. nn_ff_robust and
nn_cf_robust have one set, ``rig_robust``, trained on rig measurements over randomised
plants (docs/robustness.md); every preset uses it. nn_plus has one set too, ``rig_plus``:
rig measurements over random profiles and randomised plants (docs/estimators-neural.md).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from twomass_common.errors import ModelFileError
from twomass_estimators import registry
from twomass_estimators.base import Estimator
from twomass_estimators.neural import modelfile
from twomass_estimators.neural.infer import NeuralEstimator
from twomass_estimators.neural.linear import LinearEstimator

__all__ = ["MODELS_DIR", "NAMES", "PLUS", "PLUS_NAMES", "PRESET_SETS", "ROBUST", "ROBUST_NAMES",
           "create", "linear", "model_paths", "nn_cf", "nn_cf_robust", "nn_ff", "nn_ff_opt",
           "nn_ff_robust", "nn_plus"]

# Package data, found the same way in a checkout, a pip install and a colcon install.
MODELS_DIR = Path(str(resources.files("twomass_estimators") / "models"))
NAMES = ("nn_ff", "nn_cf", "nn_ff_opt", "linear")  # one set per preset
# Trained over randomised plants (shipped.robust_plants): one set, rig measurements.
# Here, not in shipped, so that loading a network never imports torch.
ROBUST = "rig_robust"
ROBUST_NAMES = ("nn_ff_robust", "nn_cf_robust")
# A network on a steady-state Kalman filter's estimate and Laguerre filters, trained on
# random profiles over randomised plants: one set, rig measurements.
PLUS = "rig_plus"
PLUS_NAMES = ("nn_plus",)
# Measurement preset of a run -> shipped model set trained on those measurements.
PRESET_SETS = {"rig": "rig", "clean": "clean", "ideal": "clean"}


def model_paths(name: str, *, preset: str = "rig", model: str | None = None) -> tuple[Path,
                                                                                      Path]:
    """The w2 and ms model files ``name`` loads for ``preset`` (or from ``model``)."""
    if model:
        if "," in model:
            a, _, b = model.partition(",")
            return Path(a.strip()), Path(b.strip())
        folder = Path(model)
        if not folder.is_dir():
            raise ModelFileError(f"model {model!r} for {name}: expected a folder with "
                                 f"{name}_w2.json and {name}_ms.json, or W2FILE,MSFILE")
    else:
        if preset not in PRESET_SETS:
            raise ModelFileError(f"no shipped {name} models for preset {preset!r} "
                                 f"(expected one of: {', '.join(PRESET_SETS)})")
        folder = MODELS_DIR / (ROBUST if name in ROBUST_NAMES else
                               PLUS if name in PLUS_NAMES else PRESET_SETS[preset])
    return folder / f"{name}_w2.json", folder / f"{name}_ms.json"


def create(name: str, *, preset: str = "rig", model: str | None = None,
           **options: object) -> Estimator:
    """Load the two model files of ``name`` and build its estimator."""
    if options:
        raise ModelFileError(f"{name}: unknown option {sorted(options)[0]!r}")
    p_w2, p_ms = model_paths(name, preset=preset, model=model)
    w2 = modelfile.load(p_w2, target="w2")
    ms = modelfile.load(p_ms, target="ms")
    linear = name == "linear"
    for m, p in ((w2, p_w2), (ms, p_ms)):
        if (m.arch.arch == "linear") != linear:
            raise ModelFileError(f"model file '{p}' is a {m.arch.arch} model, expected "
                                 f"{'a linear' if linear else 'a network'} model for {name}")
    cls = LinearEstimator if linear else NeuralEstimator
    return cls(name, w2, ms)


def _entry(name: str) -> registry.Entry:
    def make(*, preset: str = "rig", model: str | None = None, **options: object) -> Estimator:
        return create(name, preset=preset, model=model, **options)
    return registry.Entry(make)


# Entry points of the group twomass.estimators (setup.py) name these objects.
nn_ff = _entry("nn_ff")
nn_cf = _entry("nn_cf")
nn_ff_opt = _entry("nn_ff_opt")
linear = _entry("linear")
nn_ff_robust = _entry("nn_ff_robust")
nn_cf_robust = _entry("nn_cf_robust")
nn_plus = _entry("nn_plus")
