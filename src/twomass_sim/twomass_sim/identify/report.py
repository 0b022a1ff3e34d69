"""The identification report: Bode plots measured vs model, the time-domain fit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from twomass_common.files import write_with

__all__ = ["plot_bode", "plot_fit"]


def _save(fig: Any, p: Path) -> Path:
    """Write a figure by the output rules (atomic; a report folder's own files replaced)."""
    try:
        write_with(p, lambda fh: fig.savefig(fh, format="png", dpi=110), "figure", force=True)
    finally:
        plt.close(fig)
    return p


def plot_bode(fr: dict[str, Any], out: Path) -> Path:
    """Magnitude and phase of me -> w1 (and w2) measured against the model's."""
    f = fr["f"]
    sel = (f > 0) & (f <= fr["f_max"])
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, colour in (("w1", "C0"), ("w2", "C1")):
        if fr.get(f"meas_{name}") is None:
            continue
        Hm, Hs = fr[f"meas_{name}"][sel], fr[f"model_{name}"]
        ax[0].loglog(f[sel], np.abs(Hm), ".", color=colour, ms=3,
                     label=f"me -> {name} measured")
        ax[0].loglog(fr["f_model"], np.abs(Hs), "-", color=colour, lw=1.2,
                     label=f"me -> {name} model")
        # Wrapped to (-180, 180]: measured and model phases then never differ by 360.
        ax[1].semilogx(f[sel], np.degrees(np.angle(Hm)), ".", color=colour, ms=3)
        ax[1].semilogx(fr["f_model"], np.degrees(np.angle(Hs)), "-", color=colour, lw=1.2)
    for key, style in (("f_res", "--"), ("f_anti", ":")):
        for a in ax:
            a.axvline(fr[key], color="0.4", ls=style, lw=0.8)
    ax[0].set_ylabel("|w / me| [1/s]")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("f [Hz]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"frequency response: resonance {fr['f_res']:.2f} Hz (--), "
                    f"anti-resonance {fr['f_anti']:.2f} Hz (:)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out / "bode.png")


def plot_fit(t: np.ndarray, meas: dict[str, np.ndarray], sim: dict[str, np.ndarray],
             fits: dict[str, float], out: Path, title: str) -> Path:
    """Measured and simulated w1, w2 over the validation record, with the fit %."""
    names = [n for n in ("w1", "w2") if n in meas]
    fig, ax = plt.subplots(len(names), 1, figsize=(10, 3 * len(names)), sharex=True,
                           squeeze=False)
    for i, n in enumerate(names):
        ax[i, 0].plot(t, meas[n], "k", lw=0.8, label=f"{n} measured")
        ax[i, 0].plot(t, sim[n], "r--", lw=0.8, label=f"{n} model ({fits[n]:.2f} %)")
        ax[i, 0].set_ylabel(f"{n} [p.u.]")
        ax[i, 0].legend(fontsize=8, loc="upper right")
    ax[-1, 0].set_xlabel("t [s]")
    ax[0, 0].set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out / "fit.png")
