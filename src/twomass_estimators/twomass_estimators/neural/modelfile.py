"""Model files: one JSON file per network (or linear baseline) and target. Numpy only.

A model file carries everything needed to rebuild the estimator and to know where it
came from: architecture, input design, normalisation, weights, mask, the bags and
settings it was trained on, its metrics and (after pruning) the pruning log. Loading
checks every field; anything wrong is one ``ModelFileError`` line naming the file.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twomass_common.errors import ModelFileError
from twomass_common.files import check_output, os_reason, read_input, write_text
from twomass_common.loading import StrictLoadError, parse_json, shorten
from twomass_estimators.neural.arch import Arch
from twomass_estimators.neural.features import InputDesign
from twomass_estimators.neural.norm import TARGETS, Normalisation

__all__ = ["FORMAT", "VERSION", "NeuralModel", "check_writable", "first_non_finite", "load",
           "save"]

FORMAT = "twomass-estimator-model"
VERSION = 1
_REQUIRED = ("format", "version", "target", "arch", "inputs", "normalisation", "weights",
             "mask", "connections", "training", "metrics")


@dataclass
class NeuralModel:
    """A trained estimator of one target: what a model file holds, in memory."""

    target: str
    arch: Arch
    design: InputDesign
    norm: Normalisation
    theta: np.ndarray  # normalised-space weights, layout of ``arch``
    mask: np.ndarray  # bool, True = connection present
    training: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    history: list[dict[str, Any]] = field(default_factory=list)

    @property
    def connections(self) -> int:
        """Nonzero weights and biases (the paper's neural connections)."""
        return int(np.count_nonzero(self.theta * self.mask))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Estimates [p.u.] for raw input rows X [N, d] (``design`` features)."""
        Xn = (X - self.norm.x_offset) / self.norm.x_scale
        return (self.arch.predict(self.theta * self.mask, Xn) * self.norm.y_scale
                + self.norm.y_offset)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document."""
        th = self.arch.split(self.theta * self.mask)
        mk = self.arch.split(self.mask.astype(float))
        return {
            "format": FORMAT, "version": VERSION, "target": self.target,
            "arch": {"kind": self.arch.arch, "inputs": self.arch.d,
                     "hidden": self.arch.h, "activation": "tanh", "output": "linear"},
            "inputs": {**self.design.to_dict(), "names": self.design.names()},
            "normalisation": self.norm.to_dict(),
            "weights": {k: v.tolist() for k, v in th.items()},
            "mask": {k: v.astype(int).tolist() for k, v in mk.items()},
            "connections": self.connections,
            "training": self.training, "metrics": self.metrics, "history": self.history,
        }


def first_non_finite(obj: Any, where: str = "") -> str | None:
    """Dotted path of the first NaN or infinite number in a JSON-like value, or None."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return None
    if isinstance(obj, (int, float, np.number)):
        return None if math.isfinite(float(obj)) else (where or "value")
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            return where or "value"
        return None
    if isinstance(obj, dict):
        for k, v in obj.items():
            found = first_non_finite(v, f"{where}.{k}" if where else str(k))
            if found is not None:
                return found
        return None
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            found = first_non_finite(v, f"{where}[{i}]")
            if found is not None:
                return found
    return None


def save(model: NeuralModel, path: str | Path, *, force: bool = False) -> None:
    """Write ``model`` as JSON (parent folders are created); every number must be finite.

    By the output rules of ``twomass_common.files``: an existing file only with
    ``force``, never through a symbolic link, and written whole or not at all.
    """
    p = Path(path)
    doc = model.to_dict()
    bad = first_non_finite(doc)
    if bad is not None:
        # A model whose weights or recorded error diverged estimates nothing useful, and
        # NaN or Infinity would make the file invalid JSON for every other reader.
        raise ModelFileError(f"model file '{p}': not written, {bad} is not a finite number "
                             "(the training or pruning diverged)")
    try:
        if str(path):
            p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelFileError(f"model file '{path}': cannot create its folder "
                             f"({os_reason(exc)})") from None
    write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n", "model file",
               force=force, error=ModelFileError)


def check_writable(path: str | Path, *, force: bool = False) -> None:
    """Refuse a model file ``save`` would refuse, before the work that makes it."""
    if str(path) and not Path(path).parent.exists():
        return  # save creates the folder
    check_output(path, "model file", force=force, error=ModelFileError)


def _array(doc: dict[str, Any], section: str, name: str, shape: tuple[int, ...],
           where: str) -> np.ndarray:
    sec = doc[section]
    if not isinstance(sec, dict) or name not in sec:
        raise ModelFileError(f"{where}: {section} lacks {name!r}")
    try:
        if _has_bool(sec[name]):
            raise TypeError(name)  # JSON true is 1.0 to numpy; not a weight
        a = np.asarray(sec[name], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ModelFileError(f"{where}: {section}.{name} must be numbers") from None
    if a.size == 0 and int(np.prod(shape)) == 0:
        return a.reshape(shape)
    if a.shape != shape:
        raise ModelFileError(f"{where}: {section}.{name} has shape {list(a.shape)}, "
                             f"expected {list(shape)} for this architecture")
    if not np.all(np.isfinite(a)):
        raise ModelFileError(f"{where}: {section}.{name} holds NaN or infinite values")
    return a


def _has_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, list) and any(_has_bool(v) for v in value)


def from_dict(doc: Any, where: str, *, target: str | None = None) -> NeuralModel:
    """Rebuild and check a model from its JSON document."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"{where}: expected a JSON object")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise ModelFileError(f"{where}: missing field {missing[0]!r} (a model file has: "
                             f"{', '.join(_REQUIRED)})")
    if doc["format"] != FORMAT:
        raise ModelFileError(f"{where}: format {shorten(doc['format'])}, expected {FORMAT!r}")
    bad = first_non_finite(doc)
    if bad is not None:
        raise ModelFileError(f"{where}: {bad} is not a finite number (expected finite "
                             "weights, normalisation and metrics)")
    for key, kind in (("training", dict), ("metrics", dict), ("history", list)):
        if doc.get(key) is not None and not isinstance(doc[key], kind):
            raise ModelFileError(f"{where}: {key} must be a "
                                 f"{'mapping' if kind is dict else 'list'}")
    if doc["version"] != VERSION:
        raise ModelFileError(f"{where}: version {shorten(doc['version'])}, expected {VERSION}")
    if doc["target"] not in TARGETS:
        raise ModelFileError(f"{where}: target {shorten(doc['target'])}, expected one of "
                             f"{', '.join(TARGETS)}")
    if target is not None and doc["target"] != target:
        raise ModelFileError(f"{where}: this is a model of {doc['target']}, expected a "
                             f"model of {target}")
    a = doc["arch"]
    if not isinstance(a, dict) or not {"kind", "inputs", "hidden"} <= set(a):
        raise ModelFileError(f"{where}: arch must have kind, inputs and hidden")
    try:
        arch = Arch(str(a["kind"]), int(a["inputs"]), int(a["hidden"]))
    except (TypeError, ValueError):
        raise ModelFileError(f"{where}: arch.inputs and arch.hidden must be integers") \
            from None
    except ModelFileError as exc:
        raise ModelFileError(f"{where}: {exc}") from None
    if a.get("activation", "tanh") != "tanh" or a.get("output", "linear") != "linear":
        raise ModelFileError(f"{where}: expected tanh hidden units and a linear output")
    design = InputDesign.from_dict(doc["inputs"], where)
    if design.n_inputs != arch.d:
        raise ModelFileError(f"{where}: the input design gives {design.n_inputs} inputs "
                             f"but arch.inputs = {arch.d}")
    n = doc["normalisation"]
    if not isinstance(n, dict):
        raise ModelFileError(f"{where}: normalisation must be a mapping")
    for k in ("y_offset", "y_scale"):
        if not isinstance(n.get(k), (int, float)) or not math.isfinite(n[k]):
            raise ModelFileError(f"{where}: normalisation.{k} must be a finite number")
    x_scale = _array(doc, "normalisation", "x_scale", (arch.d,), where)
    if np.any(x_scale <= 0) or n["y_scale"] <= 0:
        raise ModelFileError(f"{where}: normalisation scales must be > 0")
    norm = Normalisation(_array(doc, "normalisation", "x_offset", (arch.d,), where),
                         x_scale, float(n["y_offset"]), float(n["y_scale"]))
    shapes = arch.shapes()
    theta = arch.join({k: _array(doc, "weights", k, s, where) for k, s in shapes.items()})
    mask_f = arch.join({k: _array(doc, "mask", k, s, where) for k, s in shapes.items()})
    if not np.all((mask_f == 0) | (mask_f == 1)):
        raise ModelFileError(f"{where}: mask entries must be 0 or 1")
    mask = mask_f.astype(bool)
    if np.any(theta[~mask] != 0):
        raise ModelFileError(f"{where}: a masked (pruned) weight is not zero")
    model = NeuralModel(str(doc["target"]), arch, design, norm, theta, mask,
                        dict(doc["training"] or {}), dict(doc["metrics"] or {}),
                        list(doc.get("history") or []))
    if model.connections != doc["connections"]:
        raise ModelFileError(f"{where}: connections = {shorten(doc['connections'])} but the "
                             f"weights hold {model.connections} nonzero values")
    return model


# Where the shipped model sets live (package data), named in the missing-file error.
_SHIPPED = Path(__file__).resolve().parents[1] / "models"


def load(path: str | Path, *, target: str | None = None) -> NeuralModel:
    """Read and check a model file; ``target`` (w2 or ms) must match when given."""
    p = Path(path)
    text = read_input(p, "model file", error=ModelFileError, missing_hint=(
        f" (the shipped models are in {_SHIPPED}/<preset>/, made again by `twomass "
        "train-all`; `twomass train` makes one of your own)"))
    try:
        doc = parse_json(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"model file '{p}' is not valid JSON (line {exc.lineno}: "
                             f"{exc.msg})") from None
    except StrictLoadError as exc:
        raise ModelFileError(f"model file '{p}': {exc}") from None
    except RecursionError:
        raise ModelFileError(f"model file '{p}' is nested too deeply to be a model "
                             "file") from None
    return from_dict(doc, f"model file '{p}'", target=target)
