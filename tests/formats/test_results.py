"""The ``analyze`` result files take their parameter columns and decimals from the catalogue."""

import csv
import dataclasses
import json

import numpy as np
import pytest
from gaitdash.core import catalogue
from gaitdash.core.analysis import analyze
from gaitdash.core.summary import AnalysisSummary
from gaitdash.formats import results
from gaitdash.formats.results import write_analysis
from gaitdash.lab.simulate import simulate_walk


@pytest.fixture(scope="module")
def analysis():
    return analyze(simulate_walk(duration_s=30, seed=4, noise_deg=0.3).recording())


def _read(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _decimals(cell: str) -> int:
    return len(cell.partition(".")[2])


def test_parameters_csv_columns_and_decimals_are_the_catalogue(analysis, tmp_path):
    files = write_analysis(analysis, tmp_path)
    table = _read(files["parameters"])
    head, body = table[0], table[1:]
    st = {p.id: p for p in catalogue.in_group("spatiotemporal")}
    expected = [
        "side",
        "cycle",
        "start",
        "end",
        st["stride_time_s"].csv_column,
        st["stance_percent"].csv_column,
        *(p.csv_column for p in catalogue.in_group("table6")),
        "toe_off",
        st["swing_percent"].csv_column,
        st["step_time_s"].csv_column,
    ]
    assert head == expected
    # the contract's columns (recording-format.md) are still the first ones
    assert head[:6] == ["side", "cycle", "start", "end", "stride_time", "stance_percent"]
    by_column = {p.csv_column: p for p in catalogue.CATALOGUE if p.csv_column}
    assert body
    for j, name in enumerate(head):
        if name in by_column:
            cells = [r[j] for r in body if r[j]]
            assert cells, name
            assert {_decimals(c) for c in cells} == {by_column[name].csv_decimals}, name
    # summary.json: today's dict, which reads back to the same summary
    written = json.loads(files["summary"].read_text())
    assert written == analysis.summary().to_dict()
    assert AnalysisSummary.from_dict(written) == analysis.summary()


def test_a_changed_catalogue_changes_the_csv(analysis, tmp_path, monkeypatch):
    """Nothing in the writer repeats the catalogue: change a decimal there, the file follows."""
    changed = tuple(
        dataclasses.replace(p, csv_decimals=1) if p.id == "KFE3" else p
        for p in catalogue.TABLE6_PARAMETERS
    )
    monkeypatch.setattr(results, "TABLE6_PARAMETERS", changed)
    table = _read(write_analysis(analysis, tmp_path)["parameters"])
    j = table[0].index("KFE3")
    assert {_decimals(r[j]) for r in table[1:]} == {1}
    k = table[0].index("KFE2")
    assert {_decimals(r[k]) for r in table[1:]} == {3}
    kfe3 = np.array([float(r[j]) for r in table[1:] if r[0] == "right"])
    assert kfe3 == pytest.approx(analysis.sides["right"].table6["KFE3"], abs=0.05)
