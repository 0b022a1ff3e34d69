"""What ``twomass report --quick`` makes: every table and plot, one page.

The README's example makes the report once per suite (tests/test_readme.py runs these
checks on it): a second ``report --quick`` would cost minutes.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

from twomass_estimators.neural.shipped import recipes

PRESETS = ("clean", "rig")
EVAL_PLOTS = ("nn_ff.png", "nn_cf.png", "nn_ff_opt.png", "errors.png")
FIG_PLOTS = {"fig8": ("fig8_closed_loop.png", "fig8_closed_loop_sources.png"),
             "fig10": ("fig10_rig_02.png", "fig10_rig_02_sources.png", "fig10_rig_04.png",
                       "fig10_rig_04_sources.png")}
PNG = b"\x89PNG\r\n\x1a\n"

__all__ = ["every_step_wrote_its_files", "html_is_self_contained",
           "markdown_has_every_table_and_plot"]


def every_step_wrote_its_files(report: Path) -> None:
    """Bags, model files of every estimator, evaluation and experiment outputs exist."""
    for p in PRESETS:
        for scen in ("training", "testing"):
            assert (report / "bags" / f"{scen}_{p}" / "metadata.yaml").is_file()
        for n in (r.name for r in recipes(p)):
            for target in ("w2", "ms"):
                assert (report / "models" / p / f"{n}_{target}.json").is_file()
        ev = report / f"eval_{p}"
        metrics = json.loads((ev / "metrics.json").read_text())["estimators"]
        assert {"nn_ff", "nn_cf", "nn_ff_opt", "kalman"} <= set(metrics)
        for png in EVAL_PLOTS:
            assert (ev / png).read_bytes().startswith(PNG), png
    for fig, pngs in FIG_PLOTS.items():
        assert (report / fig / "table.md").is_file()
        runs = json.loads((report / fig / "metrics.json").read_text())["runs"]
        assert runs, fig
        for png in pngs:
            assert (report / fig / png).read_bytes().startswith(PNG), png


def markdown_has_every_table_and_plot(report: Path) -> None:
    """report.md: the eq. 12 table with the paper's values, both experiments, every image."""
    md = (report / "report.md").read_text()
    assert "| estimator | clean: w2 [%]" in md
    # The paper's eq. 12 figures of FF, CF and pruned FF sit beside ours.
    for row, paper in (("nn_ff", "| 1.6 | 0.095 |"), ("nn_cf", "| 2.2 | 0.118 |"),
                       ("nn_ff_opt", "| 1.1 | 0.075 |")):
        line = next(x for x in md.splitlines() if x.startswith(f"| {row} |"))
        assert line.endswith(paper), line
    assert "the paper's Fig. 8" in md and "the paper's Fig. 10" in md
    assert "| rig_04/nn_ff_opt |" in md and "| nn_ff_opt |" in md
    linked = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md))
    want = {f"eval_{p}/{png}" for p in PRESETS for png in EVAL_PLOTS}
    want |= {f"{fig}/{png}" for fig, pngs in FIG_PLOTS.items() for png in pngs}
    assert want <= linked
    for rel in linked:
        assert (report / rel).is_file(), rel
    for pkg in ("numpy", "torch", "ros-jazzy-rclpy", "rosbags", "twomass_sim"):
        assert f"| {pkg} |" in md, pkg
    assert "seed 11" in md and "seed 29" in md


def html_is_self_contained(report: Path) -> None:
    """report.html: every image a PNG data URI, no address or file outside the page."""
    page = (report / "report.html").read_text()
    srcs = re.findall(r"""src\s*=\s*["']([^"']*)["']""", page)
    md_images = re.findall(r"!\[", (report / "report.md").read_text())
    assert len(srcs) == len(md_images) > 0
    for s in srcs:
        assert s.startswith("data:image/png;base64,"), s[:60]
        assert base64.b64decode(s.split(",", 1)[1]).startswith(PNG)
    assert 'src="http' not in page
    assert not re.search(r"""(href|src)\s*=\s*["'](?!data:|#)""", page)
    assert "<link" not in page and "@import" not in page
    assert page.count("<table>") >= 5  # eq. 12, fig8, fig10, settings, timings, versions
