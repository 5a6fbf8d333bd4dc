"""vss-pin feasibility on a small grid: files, statuses from the numbers, the payload bisection."""

import csv
import math

import pytest

from vss_pin import load_robot
from vss_pin.cli import main
from vss_pin.errors import InputError
from vss_pin.studies.feasibility import (
    CSV_HEADER,
    FeasibilityConfig,
    evaluate_cell,
    largest_lines,
    run_feasibility,
    write_feasibility,
)

# few samples: the grid's point is the map, not the last digit of rho
SMALL = dict(n_configurations=20, n_plants=3, bisection_steps=4, payload_limit=40.0)


def _load(a):
    return load_robot("two_link", armature=a)


@pytest.fixture(scope="module")
def result():
    # the ungeared arm (armature 0) reaches P_ii < 0 under a wide Θ; its own gears (~5 kg m^2) do not
    cfg = FeasibilityConfig(payloads=(0, 3, 30), inertias=(0.2, 0.6), armatures=(0.0,), **SMALL)
    return run_feasibility(_load, cfg)


def test_grid_statuses_follow_from_numbers(result):
    c = result.config
    assert c.armatures == (0.0, None)  # the armature of interest (the robot's own) joins the grid
    assert len(result.cells) == 2 * 2 * 3
    statuses = {cell.status for cell in result.cells}
    assert {"feasible", "rho >= 1", "P_ii <= 0"} <= statuses
    for cell in result.cells:
        if cell.status == "P_ii <= 0":
            assert cell.p_min <= 0 and math.isnan(cell.rho) and not cell.feasible
        else:
            assert cell.p_min > 0
            assert cell.feasible == (cell.rho < 1.0)
    # an empty Θ is trivially feasible
    assert result.cell(0, 0.2, None).feasible


def test_largest_payload_is_a_bracket(result):
    assert [lp.inertia for lp in result.largest] == [0.2, 0.6]
    robot = _load(None)
    for lp in result.largest:
        assert lp.armature is None
        if math.isnan(lp.m) or lp.at_limit:
            continue
        assert lp.rho_at_m < 1.0
        above = evaluate_cell(robot, lp.m + lp.resolution, lp.inertia, result.config)
        assert not above.feasible
    lines = largest_lines(result)
    assert len(lines) == 2 and all("payload" in line or "no payload" in line for line in lines)


def test_files(result, tmp_path):
    paths = write_feasibility(result, tmp_path, command="vss-pin feasibility --robot two_link")
    assert {p.name for p in paths} == {"feasibility.csv", "feasibility.md", "feasibility.png"}
    with open(tmp_path / "feasibility.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(CSV_HEADER)
    assert len(rows) == len(result.cells)
    assert {r["armature_kg_m2"] for r in rows} == {"0", "own"}
    md = (tmp_path / "feasibility.md").read_text()
    assert "P<0" in md and "Largest payload range" in md and "vss-pin feasibility" in md


def test_cli_prints_the_largest_payload_and_timing(tmp_path, capsys):
    argv = [
        "feasibility", "--robot", "two_link", "--armature", "0", "--payloads", "0,3",
        "--inertias", "0.2", "--armatures", "0", "--configurations", "20", "--plants", "3",
        "--no-progress", "--out", str(tmp_path),
    ]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "armature 0 kg m^2, links ±20 %:" in out and "cells in" in out
    assert (tmp_path / "feasibility.png").is_file()


def test_bad_grids_raise():
    with pytest.raises(InputError, match="inertias"):
        FeasibilityConfig(inertias=(1.5,))
    with pytest.raises(InputError, match="payloads"):
        FeasibilityConfig(payloads="0,x")
    with pytest.raises(InputError, match="armature"):
        FeasibilityConfig(armature=-1.0)
