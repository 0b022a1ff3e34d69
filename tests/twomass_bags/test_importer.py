"""``twomass_bags.importer``: CSV and MAT files into run bags, every bad input refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from twomass_bags.bagio import read_run, sample_table
from twomass_bags.importer import ImportSpec, import_file, parse_pairs
from twomass_common import topics
from twomass_common.errors import BagError, ConfigError

N = 500
TS = 1e-3


def signals() -> dict[str, np.ndarray]:
    """A short measured-looking run: t, speeds in rpm, torques in p.u."""
    t = np.arange(N) * TS
    return {"t": t, "w1": 725.0 * np.sin(5 * t), "w2": 725.0 * np.sin(5 * t - 0.05),
            "me": 0.3 * np.cos(5 * t), "me_ref": 0.31 * np.cos(5 * t),
            "w_ref": np.full(N, 725.0), "mL": np.full(N, 0.1)}


def write_csv(path: Path, cols: dict[str, np.ndarray]) -> Path:
    """Write ``cols`` as a CSV with a header row."""
    names = list(cols)
    lines = [",".join(names)] + [",".join(repr(float(cols[n][i])) for n in names)
                                 for i in range(len(cols[names[0]]))]
    path.write_text("\n".join(lines) + "\n")
    return path


RPM = ImportSpec(units="rpm", w_nominal=1450.0)


def test_csv_becomes_the_contract_topics(tmp_path: Path) -> None:
    """Every column lands on its topic at the file's stamps, speeds in p.u., source import."""
    src = write_csv(tmp_path / "run.csv", signals())
    info = import_file(src, tmp_path / "bag", RPM)
    run = read_run(tmp_path / "bag")
    assert run.info["source"] == "import" and info["samples"] == N
    assert math.isclose(run.info["Ts"], TS, rel_tol=1e-9)
    meas = run.topic(topics.MEASUREMENT)
    assert meas.names == topics.MEASUREMENT_NAMES
    assert np.array_equal(meas.t_ns, np.arange(N) * 1_000_000)
    assert np.allclose(meas["w1"], 0.5 * np.sin(5 * np.arange(N) * TS))
    assert np.allclose(run.topic(topics.COMMAND)["me_ref"], signals()["me_ref"])
    assert np.allclose(run.topic(topics.REFERENCE)["w_ref"], 0.5)
    assert np.allclose(run.topic(topics.LOAD)["mL"], 0.1)
    cols = sample_table(run)
    assert np.allclose(cols["w2"], cols["w2_meas"]) and np.isnan(cols["ms"]).all()
    assert np.allclose(cols["mL"], 0.1)


def test_mat_file_with_map_and_scale(tmp_path: Path) -> None:
    """A .mat file with other column names, a torque scale and speeds in rad/s."""
    s = signals()
    w_n = 1450.0 * 2 * math.pi / 60
    scipy.io.savemat(tmp_path / "run.mat", {"time": s["t"], "n_mot": s["w1"] * math.pi / 30,
                                            "m_mot": s["me"] * 80.0})
    spec = ImportSpec(time="time", mapping=parse_pairs("w1=n_mot,me=m_mot", "--map",
                                                       numbers=False),
                      scale={"m_mot": 1 / 80.0}, units="rad/s", w_nominal=w_n)
    import_file(tmp_path / "run.mat", tmp_path / "bag", spec)
    meas = read_run(tmp_path / "bag").topic(topics.MEASUREMENT)
    assert meas.names == ("w1", "me")  # no load encoder: no w2
    assert np.allclose(meas["me"], s["me"]) and np.allclose(meas["w1"], s["w1"] / 1450)


def bad(tmp_path: Path, cols: dict[str, np.ndarray] | None = None, *, text: str | None = None,
        spec: ImportSpec = RPM) -> str:
    """The one-line error of importing a bad file; checks that no bag is left."""
    src = tmp_path / "bad.csv"
    if text is not None:
        src.write_text(text)
    else:
        write_csv(src, cols or signals())
    with pytest.raises((BagError, ConfigError)) as exc:
        import_file(src, tmp_path / "bag", spec)
    assert not (tmp_path / "bag").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.csv"]  # no temporary folder
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_non_finite_value_names_row_and_column(tmp_path: Path) -> None:
    """A NaN names its row (and line) and its column."""
    s = signals()
    s["me"][7] = np.nan
    assert "row 8 (line 9), column 'me': nan" in bad(tmp_path, s)


def test_time_not_increasing(tmp_path: Path) -> None:
    """A time that steps back is refused where it does."""
    s = signals()
    s["t"][100] = s["t"][99]
    assert "row 101" in bad(tmp_path, s) and "strictly increasing" in bad(tmp_path, s)


def test_varying_period(tmp_path: Path) -> None:
    """A period that varies by more than 1 % is refused."""
    s = signals()
    s["t"][200:] += 0.1e-3
    assert "at most 1%" in bad(tmp_path, s)


def test_missing_column_lists_the_columns(tmp_path: Path) -> None:
    """A missing column names the columns found."""
    s = signals()
    del s["me"]
    msg = bad(tmp_path, s)
    assert "no column 'me'" in msg and "t, w1, w2, me_ref, w_ref, mL" in msg


def test_unknown_unit_and_empty_file(tmp_path: Path) -> None:
    """An unknown unit and an empty file are refused in one line each."""
    assert "unknown unit" in bad(tmp_path, spec=ImportSpec(units="krpm"))
    assert "is empty" in bad(tmp_path, text="")
    assert "no samples" in bad(tmp_path, text="t,w1,me\n")


def test_existing_output_is_kept(tmp_path: Path) -> None:
    """An existing output bag is refused and left as it was."""
    src = write_csv(tmp_path / "run.csv", signals())
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagError, match="already exists"):
        import_file(src, tmp_path / "bag", RPM)
