"""``twomass report``: from nothing to the paper's results, as DIR/report.md and report.html.

The steps are the project's own workflows, called in order, each writing into DIR:

1. ``trainall.train_all``: simulate the ``training`` and ``testing`` runs of each
   measurement preset (true feedback, as the paper's Fig. 1), train FF, CF and the
   linear baseline, prune FF into ``nn_ff_opt`` (section 4): ``bags/``, ``models/``.
2. ``evaluation.evaluate``: every estimator with the new models over the testing run
   (eq. 12, plots as the paper's Figs. 5-7): ``eval_<preset>/``.
3. ``experiment``: the closed loop of Figs. 8 and 10 with the new models fed back:
   ``fig8/``, ``fig10/``.

Then the tables and plots are set beside the paper's figures in one markdown file and
one self-contained HTML file (images inlined as data URIs). ROS-free.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import importlib.metadata
import json
import platform
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twomass_common.errors import ConfigError
from twomass_common.files import write_text
from twomass_common.scenarios import BUILTIN
from twomass_sim.cluster import Engine, Task

__all__ = ["PAPER_EQ12", "Report", "ReportSettings", "make_report", "package_versions",
           "render_html", "render_markdown", "settings_for"]

# The paper's eq. 12 errors [%] of its 6-8-1 networks on its simulated test signals
# (ideal sensors), read from its Fig. 7 and the text that sums it up: (w2, ms).
PAPER_EQ12: dict[str, tuple[float, float]] = {
    "nn_cf": (2.2, 0.118),
    "nn_ff": (1.6, 0.095),
    "nn_ff_opt": (1.1, 0.075),
}
# Estimators of the eq. 12 table, in its order: the paper's three, then the others.
# nn_plus is the shipped rig_plus set (its training takes minutes of its own: train-all
# --presets rig_plus); the others are the networks this report trained.
EVAL_ORDER = ("nn_ff_opt", "nn_ff", "nn_cf", "linear", "kalman", "luenberger", "nn_plus")
VERSION_PACKAGES = ("numpy", "torch", "ros-jazzy-rclpy", "rosbags", "twomass_common",
                    "twomass_bags", "twomass_plant", "twomass_control", "twomass_estimators",
                    "twomass_sim", "twomass_nodes", "twomass_bringup", "twomass_cli")


@dataclass(frozen=True)
class ReportSettings:
    """What a report runs: presets trained, restarts, closed-loop sources and length."""

    quick: bool
    presets: tuple[str, ...] = ("clean", "rig")
    restarts: int | None = None  # None: each shipped recipe's own (6)
    plant: str = "rig"  # preset of the closed-loop experiments
    sources: tuple[str, ...] = ()  # () : every source of twomass experiment
    duration: float | None = None  # s; None: the figures' whole scenarios
    figures: tuple[str, ...] = ("fig8", "fig10")


def settings_for(quick: bool) -> ReportSettings:
    """The settings of ``twomass report`` (``quick``: one restart, fewer and shorter runs)."""
    if quick:
        return ReportSettings(True, restarts=1,
                              sources=("true", "none", "nn_ff_opt", "kalman"), duration=2.0)
    return ReportSettings(False)


@dataclass
class Block:
    """One piece of the report, rendered both as markdown and as HTML."""

    kind: str  # "h1".."h3", "p", "table", "img", "pre"
    text: str = ""
    header: tuple[str, ...] = ()
    rows: list[tuple[str, ...]] = field(default_factory=list)
    path: Path | None = None  # img: the PNG


@dataclass
class Report:
    """The blocks of a report and the files it consists of."""

    out: Path
    blocks: list[Block] = field(default_factory=list)

    def h(self, level: int, text: str) -> None:
        """Add a heading."""
        self.blocks.append(Block(f"h{level}", text))

    def p(self, text: str) -> None:
        """Add a paragraph (inline `code` allowed)."""
        self.blocks.append(Block("p", text))

    def table(self, header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
        """Add a table of strings."""
        self.blocks.append(Block("table", header=tuple(header),
                                 rows=[tuple(r) for r in rows]))

    def img(self, path: Path, caption: str) -> None:
        """Add a PNG below DIR with a caption."""
        self.blocks.append(Block("img", caption, path=path))

    def pre(self, text: str) -> None:
        """Add preformatted text."""
        self.blocks.append(Block("pre", text))

    @property
    def images(self) -> list[Path]:
        """Every PNG the report shows."""
        return [b.path for b in self.blocks if b.kind == "img" and b.path is not None]


def render_markdown(rep: Report) -> str:
    """The report as markdown; images are linked relative to DIR."""
    out: list[str] = []
    for b in rep.blocks:
        if b.kind.startswith("h"):
            out += ["#" * int(b.kind[1]) + " " + b.text, ""]
        elif b.kind == "p":
            out += [b.text, ""]
        elif b.kind == "table":
            out.append("| " + " | ".join(b.header) + " |")
            out.append("|" + "---|" * len(b.header))
            out += ["| " + " | ".join(r) + " |" for r in b.rows]
            out.append("")
        elif b.kind == "img" and b.path is not None:
            rel = b.path.relative_to(rep.out).as_posix()
            out += [f"![{b.text}]({rel})", "", f"*{b.text}*", ""]
        elif b.kind == "pre":
            out += ["```", b.text, "```", ""]
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape text for HTML and turn `code` and **bold** into their tags."""
    s = html.escape(text)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}table{border-collapse:collapse;margin:.5em 0 1.2em}
td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}
td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
figure{margin:1em 0}figcaption{font-size:90%;color:#555}code,pre{background:#f4f4f4}
pre{padding:.6em;overflow-x:auto}"""


def render_html(rep: Report) -> str:
    """The report as one HTML page with every image inlined (no file or address outside)."""
    body: list[str] = []
    title = next((b.text for b in rep.blocks if b.kind == "h1"), "twomass report")
    for b in rep.blocks:
        if b.kind.startswith("h"):
            body.append(f"<{b.kind}>{_inline(b.text)}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{_inline(b.text)}</p>")
        elif b.kind == "table":
            head = "".join(f"<th>{_inline(c)}</th>" for c in b.header)
            rows = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                           for r in b.rows)
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif b.kind == "img" and b.path is not None:
            data = base64.b64encode(b.path.read_bytes()).decode("ascii")
            body.append(f'<figure><img alt="{html.escape(b.text)}" '
                        f'src="data:image/png;base64,{data}"><figcaption>'
                        f"{_inline(b.text)}</figcaption></figure>")
        elif b.kind == "pre":
            body.append(f"<pre>{html.escape(b.text)}</pre>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def package_versions() -> dict[str, str]:
    """Installed versions of the packages the results depend on."""
    out = {}
    for name in VERSION_PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _f(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _models_of(models: Path, preset: str) -> dict[str, str]:
    """The ``--model NAME=FOLDER`` map of the model set this report trained for ``preset``."""
    from twomass_estimators.neural.shipped import recipes

    return {r.name: str(models / preset) for r in recipes(preset)}


def _train(out: Path, s: ReportSettings, engine: Engine, threads: int) -> None:
    from twomass_sim.trainall import train_all

    train_all(list(s.presets), work=out / "bags", models=out / "models", restarts=s.restarts,
              engine=engine, threads=threads)


def _evaluate(out: Path, preset: str, threads: int = 1) -> Any:
    from twomass_estimators import registry
    from twomass_estimators.evaluation.evaluate import evaluate_run, write_outputs
    from twomass_estimators.neural.threads import set_threads

    set_threads(threads)

    # A fixed set, not every registered plug-in: the report compares what the paper has.
    names = [n for n in EVAL_ORDER if n in registry.available()]
    ev = evaluate_run(out / "bags" / f"testing_{preset}", names=names, preset=preset,
                      models=_models_of(out / "models", preset))
    write_outputs(ev, out / f"eval_{preset}")
    return ev


def _experiment(out: Path, figure: str, s: ReportSettings, say: Callable[[str], None],
                engine: Engine
                ) -> tuple[list[Any], dict[str, dict[str, float | None]], list[Path], list[str]]:
    """One closed-loop experiment with the report's models; its runs, metrics and plots."""
    from twomass_sim import experiment as ex

    d = out / figure
    sources = s.sources or ex.SOURCES
    models = _models_of(out / "models", s.plant)
    runs = [dataclasses.replace(r, cfg=dataclasses.replace(r.cfg, models=models))
            for r in ex.plan(figure, d, plant=s.plant, sources=sources, duration=s.duration)]
    metrics: dict[str, dict[str, float | None]] = {}
    tables = {}
    failed = []
    done = engine.run([Task(r.key, ex.measured_run, (r,)) for r in runs], f"{figure} runs")
    for r, (why, run_m, table) in zip(runs, done, strict=True):
        if why:
            failed.append(f"{figure} run {r.key} stopped early: {why}")
        if run_m is not None:
            metrics[r.key], tables[r.key] = run_m, table
    ex.write_metrics(d, metrics)
    ex.write_table(d, figure, metrics, plant=s.plant, graph=None)
    plots = ex.write_plots(d, figure, runs, tables)
    say(f"{figure}: {len(metrics)} runs, {d / 'table.md'}")
    return runs, metrics, plots, failed


def _eq12_section(rep: Report, evs: dict[str, Any]) -> None:
    rep.h(2, "Open-loop estimation: eq. 12 on the testing run")
    rep.p("Each estimator sees the measured w1 and me of the `testing` run (never used for "
          "training or selection) sample by sample and is judged against the plant's true "
          "w2 and ms with eq. 12 (mean |x - x_hat| x 100 %, in p.u.). `clean` has ideal "
          "sensors, the conditions of the paper's simulation; `rig` has 36000 ppr encoders "
          "and torque noise, as the laboratory rig. The paper's figures are for its 6-8-1 "
          "networks on its own simulated test signals; it gives none for rig data.")
    header = ["estimator"]
    for p in evs:
        header += [f"{p}: w2 [%]", f"{p}: ms [%]", f"{p}: connections"]
    header += ["paper: w2 [%]", "paper: ms [%]"]
    rows = []
    names = [n for n in EVAL_ORDER if any(n in ev.metrics["estimators"] for ev in evs.values())]
    names += sorted({n for ev in evs.values() for n in ev.metrics["estimators"]} - set(names))
    for n in names:
        row = [n]
        for ev in evs.values():
            m = ev.metrics["estimators"].get(n)
            if m is None:
                row += ["-", "-", "-"]
                continue
            c = m["connections"]
            row += [f"{m['w2']['eq12_percent']:.4f}", f"{m['ms']['eq12_percent']:.4f}",
                    "-" if c is None else str(c)]
        paper = PAPER_EQ12.get(n)
        row += [f"{paper[0]:g}", f"{paper[1]:g}"] if paper else ["-", "-"]
        rows.append(row)
    rep.table(header, rows)
    if any("nn_plus" in ev.metrics["estimators"] for ev in evs.values()):
        rep.p("`nn_plus` is the shipped `rig_plus` set, not retrained by the report: a "
              "network on Laguerre filters and a steady-state Kalman filter's estimate, "
              "trained on random profiles over randomised rig plants (`twomass train-all "
              "--presets rig_plus`); `twomass evaluate --suite` scores it on profiles of "
              "kinds it never saw.")
    rep.p("Connections are the nonzero weights and biases of the w2 and the ms network "
          "together (the paper's 6-8-1 has 65 per network, 71 with the cascade-forward "
          "direct weights). In the paper the cascade-forward network is the worst and the "
          "pruned feed-forward network the best, about 1.1 % for w2 and 0.075 % for ms "
          "after pruning.")
    for preset in evs:
        d = rep.out / f"eval_{preset}"
        for n, fig in (("nn_ff", "5a-b"), ("nn_cf", "5c-d"), ("nn_ff_opt", "6")):
            if (d / f"{n}.png").exists():
                rep.img(d / f"{n}.png", f"{preset}: real and estimated w2 and ms with their "
                        f"errors, {n} (as the paper's Fig. {fig})")
        if (d / "errors.png").exists():
            rep.img(d / "errors.png", f"{preset}: eq. 12 of every estimator (as the paper's "
                    "Fig. 7)")


def _closed_loop_section(rep: Report, figure: str, metrics: dict[str, dict[str, float | None]],
                         plots: list[Path], s: ReportSettings) -> None:
    from twomass_sim.experiment import FIGURES

    fig = FIGURES[figure]
    rep.h(2, f"Closed loop: the paper's Fig. {figure.removeprefix('fig')}")
    cut = f", each run cut to its first {s.duration:g} s" if s.duration else ""
    rep.p(f"Scenarios {', '.join(f'`{x}`' for x in fig.scenarios)} on preset `{s.plant}`, "
          f"controller w0 = {fig.w0:g} 1/s, xi = {fig.xi:g} (eqs. 5-9), w2 and ms fed back "
          f"from each source in turn, offline simulator{cut}. ITAE = integral of "
          "t |w_ref - w2| dt; overshoot and settling time are the worst over the reference "
          "steps; torsion RMS is the shaft-torque oscillation about its 0.2 s mean; eq. 12 is "
          "of the fed-back estimate.")
    rows = [(k, _f(m["itae"], ".5f"), _f(m["overshoot_percent"], ".1f"),
             _f(m["settling_time_s"], ".3f") if m["settling_time_s"] is not None
             else "not settled", _f(m["torsion_rms"], ".5f"), _f(m["eq12_w2"], ".3f"),
             _f(m["eq12_ms"], ".3f")) for k, m in metrics.items()]
    rep.table(["run", "ITAE [p.u. s^2]", "overshoot [%]", "settling [s]",
               "torsion RMS [p.u.]", "eq. 12 w2 [%]", "eq. 12 ms [%]"], rows)
    rep.p("**Paper.** " + fig.paper)
    for p in plots:
        what = ("one row per source: w_ref, w1, w2 and ms with the fed-back estimates"
                if p.stem.endswith("_sources") else
                "w_ref and w2, ms, me and mL of every source")
        rep.img(p, f"{p.stem}: {what}")


def _settings_section(rep: Report, s: ReportSettings, timings: dict[str, float]) -> None:
    from twomass_estimators.neural.shipped import recipes
    from twomass_plant.params import preset as plant_preset

    rep.h(2, "Settings, seeds and versions")
    rows = [("mode", "quick (`--quick`)" if s.quick else "full"),
            ("presets trained", ", ".join(s.presets)),
            ("restarts per network", "each recipe's own" if s.restarts is None
             else str(s.restarts)),
            ("closed-loop preset", s.plant),
            ("closed-loop sources", ", ".join(s.sources) if s.sources else "all"),
            ("closed-loop run length", f"first {s.duration:g} s" if s.duration
             else "whole scenarios")]
    for name in ("training", "testing"):
        sc = BUILTIN[name]()
        rows.append((f"scenario `{name}`", f"{sc.duration:g} s, seed {sc.seed}"))
    for p in s.presets:
        rows.append((f"plant `{p}` noise seed", str(plant_preset(p).seed)))
        for r in recipes(p):
            c = r.cfg
            restarts = c.lm.restarts if s.restarts is None else s.restarts
            how = (f"pruned from {r.prune_from}" if r.prune_from else
                   f"least squares, {c.form} window {c.window}" if c.arch == "linear" else
                   f"{c.arch}, {c.form} window {c.window}, {c.hidden} hidden, seed {c.lm.seed}, "
                   f"{restarts} restarts, <= {c.lm.epochs} epochs")
            rows.append((f"`{p}` {r.name}", how))
    rep.table(["setting", "value"], rows)
    rep.table(["step", "wall time [s]"], [(k, f"{v:.1f}") for k, v in timings.items()])
    ver = package_versions()
    rep.table(["package", "version"],
              [("python", platform.python_version()), *ver.items()])


def make_report(out: str | Path, *, quick: bool = False,
                say: Callable[[str], None] | None = None, engine: Engine | None = None,
                threads: int = 1) -> tuple[Path, list[str]]:
    """Run every step into folder ``out`` and write report.md and report.html there.

    Each network, evaluation and closed-loop run is one task of ``engine`` (default: in
    this process); the workers must see ``out`` (a shared folder on a cluster).

    Returns the HTML page and one line per closed-loop run that stopped early (the
    report shows those runs up to where they stopped, and names them).
    """
    from twomass_sim.experiment import check_out

    echo = say or (lambda text: print(f"twomass report: {text}", flush=True))
    d = Path(out)
    check_out(d)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {d}: cannot create the folder ({exc.strerror}); choose a "
                          "writable folder") from None
    s = settings_for(quick)
    engine = engine or Engine()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()

    def step(name: str, start: float) -> None:
        timings[name] = time.perf_counter() - start
        echo(f"{name}: {timings[name]:.1f} s")

    echo(f"1/3 simulate the training and testing runs, train FF, CF and linear, prune FF "
         f"({', '.join(s.presets)})")
    t = time.perf_counter()
    _train(d, s, engine, threads)
    step("simulate, train, prune", t)
    echo("2/3 evaluate every estimator on the testing runs (eq. 12)")
    t = time.perf_counter()
    evs = dict(zip(s.presets, engine.run([Task(f"evaluate {p}", _evaluate, (d, p, threads))
                                          for p in s.presets], "evaluate"), strict=True))
    step("evaluate", t)
    echo(f"3/3 closed-loop experiments {', '.join(s.figures)}")
    results = {}
    failed: list[str] = []
    for figure in s.figures:
        t = time.perf_counter()
        _, metrics, plots, bad = _experiment(d, figure, s, echo, engine)
        results[figure] = (metrics, plots)
        failed += bad
        step(f"experiment {figure}", t)
    timings["total"] = time.perf_counter() - t0

    rep = Report(d)
    rep.h(1, "twomass: the paper's results, remade")
    rep.p("Neural estimators of the load speed w2 and the shaft torque ms of a two-mass "
          "drive from the motor speed w1 and torque me alone, trained, pruned and evaluated "
          "here from simulated runs, then fed back into the PI speed controller with the "
          "k1, k2 feedbacks. Every figure below was made by this run of `twomass report"
          + (" --quick" if quick else "") + "`; the paper's figures are beside ours.")
    if quick:
        rep.p("**Quick report:** one restart per network and shorter closed-loop runs with "
              "fewer sources; the numbers are rougher than a full `twomass report`.")
    if failed:
        rep.p("**Runs that stopped early** (their samples up to then are in their bags): "
              + "; ".join(failed))
    _eq12_section(rep, evs)
    for figure, (metrics, plots) in results.items():
        _closed_loop_section(rep, figure, metrics, plots, s)
    _settings_section(rep, s, timings)
    rep.h(2, "Files")
    rep.table(["path", "what"], [
        ("`bags/`", "the simulated training and testing runs (rosbag2, MCAP)"),
        ("`models/PRESET/`", "the model files trained here (`--model NAME=FOLDER`)"),
        ("`eval_PRESET/`", "`twomass evaluate` output: metrics.json, estimates.csv, PNGs"),
        ("`fig8/`, `fig10/`", "`twomass experiment` output: bags, metrics.json, table.md, "
         "PNGs"),
        ("`settings.json`", "settings, timings and versions of this report")])
    write_text(d / "settings.json", json.dumps(
        {"settings": dataclasses.asdict(s), "timings_s": timings,
         "versions": package_versions(), "python": platform.python_version()},
        indent=1) + "\n", "report file", force=True)
    write_text(d / "report.md", render_markdown(rep), "report file", force=True)
    page = d / "report.html"
    write_text(page, render_html(rep), "report file", force=True)
    echo(f"done in {timings['total']:.1f} s: {d / 'report.md'}, {page.resolve()}")
    return page, failed
