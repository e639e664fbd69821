"""Sweep specs: the grid expands into cells with stable keys; bad specs are one line, exit 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from rtcjax.sweep.spec import SpecError, parse
from tests.test_cli import rtc, scene_dict, cyl, user_error, write_json

BASE = """
kind = "warehouse"
backend = "native"
[grid]
planners = ["autonomous", "or-hitl-fixed:5"]
robots = [1, 2]
orders = 4
seeds = [0, 1]
"""


def test_the_grid_is_the_product_of_its_axes_and_keys_are_stable():
    s = parse(BASE)
    assert len(s.cells) == 2 * 2 * 2 and len({c.key for c in s.cells}) == 8
    fixed5 = [c for c in s.cells if c.config["planner"] == "or-hitl-fixed"]
    assert {c.config["help_after"] for c in fixed5} == {5.0} and all(c.label.startswith("or-hitl-fixed:5 ") for c in fixed5)
    # the same cells in another order of the axes, written another way: the same keys
    other = parse(BASE.replace('["autonomous", "or-hitl-fixed:5"]', '["or-hitl-fixed:5", "autonomous"]')
                  .replace("[0, 1]", "[1, 0]").replace("orders = 4", "orders = [4]"))
    assert {c.key for c in other.cells} == {c.key for c in s.cells}
    assert other.identity() == s.identity()
    # one setting changed: other keys
    assert not {c.key for c in parse(BASE.replace("orders = 4", "orders = 5")).cells} & {c.key for c in s.cells}
    # resources are not part of a cell
    assert parse(BASE + "[resources]\ncpus = 2\ngpus = 0.5\nretries = 1\n").identity() == s.identity()


def test_a_warehouse_sweep_splits_its_operators_into_teams_and_keeps_the_old_keys_without():
    text = BASE.replace("robots = [1, 2]", "robots = [4]\noperators = [1, 2]")
    teamed = parse('teams = "even"\n' + text)
    assert sorted(c.config["teams"] for c in teamed.cells) == [(2, 2)] * 4 + [(4,)] * 4
    assert not {c.key for c in teamed.cells} & {c.key for c in parse(text).cells}
    assert all("teams" not in c.config for c in parse(text).cells)          # the default is left out of the key
    with pytest.raises(SpecError, match="do not split evenly"):
        parse('teams = "even"\n' + text.replace("operators = [1, 2]", "operators = [3]"))
    uneven = parse('teams = "1x1,3x1"\n' + text.replace("operators = [1, 2]", "operators = [2]"))
    assert {c.config["teams"] for c in uneven.cells} == {(1, 3)}         # SIZExCOUNT, as rtc warehouse --teams
    with pytest.raises(SpecError, match="SIZExCOUNT"):
        parse('teams = "4 robots"\n' + text)
    with pytest.raises(SpecError, match="only a warehouse sweep takes it"):
        parse('kind = "solve"\nteams = "even"\n[grid]\nplanners = ["autonomous"]\npresets = ["ch4"]\n')


def test_a_solve_sweep_takes_scene_folders_and_keys_their_content(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    write_json(folder / "a.json", scene_dict([cyl("goal", 0.5, 0.0)]))
    write_json(folder / "b.json", scene_dict([cyl("goal", 0.45, 0.1)]))
    text = 'kind = "solve"\n[grid]\nplanners = ["autonomous", "or-hitl-adaptive"]\nscenes = ["scenes"]\nnoises = [0, 0.02]\n'
    s = parse(text, tmp_path)
    assert len(s.cells) == 2 * 2 * 2
    assert {c.config["scene"] for c in s.cells} == {str(folder / "a.json"), str(folder / "b.json")}
    before = {c.key for c in s.cells}
    write_json(folder / "b.json", scene_dict([cyl("goal", 0.40, 0.1)]))      # an edited scene is another cell
    assert len(before & {c.key for c in parse(text, tmp_path).cells}) == 4


@pytest.mark.parametrize("text, message", [
    (BASE + "colour = 1\n", "grid.colour: unknown field"),
    (BASE.replace("[grid]", "flavour = 'x'\n[grid]"), "unknown field 'flavour'"),
    (BASE + "fleet = [3]\n", "grid.fleet: unknown field"),
    (BASE.replace("autonomous", "rrt"), "unknown planner 'rrt'"),
    (BASE.replace("or-hitl-fixed:5", "autonomous:5"), "only or-hitl-fixed takes ':help_after'"),
    (BASE.replace("or-hitl-fixed:5", "or-hitl-fixed:x"), "help_after in seconds"),
    (BASE + "presets = ['ch9']\n", "unknown preset 'ch9'"),
    (BASE.replace("orders = 4", "orders = 1"), "orders (1) must be at least robots (2)"),
    (BASE.replace("autonomous", "pgf"), "planner pgf needs predictor"),
    (BASE.replace('"native"', '"cuda"'), "unknown backend 'cuda'"),
    (BASE.replace('"warehouse"', '"farm"'), "kind: expected one of warehouse, solve"),
    (BASE.replace("seeds = [0, 1]", "seeds = [0, 0]"), "grid.seeds: 0 is listed twice"),
    (BASE.replace("seeds = [0, 1]", "seeds = ['a']"), "grid.seeds: expected an integer"),
    (BASE.replace("seeds = [0, 1]", "seeds = [-1]"), "non-negative"),
    (BASE.replace("seeds = [0, 1]", "seeds = []"), "grid.seeds: empty list"),
    (BASE + "time_limits = [0]\n", "time-limit must be a positive number"),
    (BASE + "[resources]\ngpus = -1\n", "resources.gpus: expected a non-negative number"),
    (BASE + "[resources]\nnodes = 4\n", "resources.nodes: unknown field"),
    (BASE.replace('"warehouse"', '"solve"'), "grid.orders: only a warehouse sweep takes it"),
    ('kind = "solve"\nallocator = "pgf"\n[grid]\nplanners = ["autonomous"]\n', "allocator: only a warehouse sweep"),
    ('kind = "solve"\n[grid]\nplanners = ["autonomous"]\nscenes = ["nowhere"]\n', "neither a scene file nor a folder"),
    ('kind = "solve"\n[grid]\nplanners = ["pgf"]\n', "use a warehouse sweep"),
    ('kind = "warehouse"\n', "grid: missing"),
    ("kind = = 1", "not TOML"),
])
def test_bad_specs_name_the_field(text, message):
    with pytest.raises(SpecError) as e:
        parse(text)
    assert message in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("text, message", [
    (BASE.replace("autonomous", "rrt"), "unknown planner 'rrt'"),
    (BASE + "colour = 1\n", "grid.colour: unknown field"),
])
def test_rtc_sweep_refuses_a_bad_spec_with_one_line_and_writes_nothing(tmp_path, text, message):
    (tmp_path / "s.toml").write_text(text)
    line = user_error(rtc("sweep", "s.toml", "--out", "sw", cwd=tmp_path))
    assert message in line and "s.toml" in line
    assert not (tmp_path / "sw").exists()


def test_rtc_sweep_refuses_bad_options(tmp_path):
    (tmp_path / "s.toml").write_text(BASE)
    user_error(rtc("sweep", "run", "s.toml", "--out", "sw", "--workers", "0", cwd=tmp_path), "--workers")
    user_error(rtc("sweep", "s.toml", "--out", "sw", "--ray", "auto", "--workers", "2", cwd=tmp_path), "--workers")
    user_error(rtc("sweep", "missing.toml", "--out", "sw", cwd=tmp_path), "missing.toml", "cannot read")
    user_error(rtc("sweep", "s.toml", "--out", "sw", "--resume", cwd=tmp_path), "holds no sweep")
    user_error(rtc("sweep", "report", "sw", cwd=tmp_path), "holds no sweep")
    assert not (tmp_path / "sw").exists()


def test_the_thesis_grids_ship_as_specs(tmp_path):
    import re

    import numpy as np

    from rtcjax.predict.features import Dataset
    from rtcjax.predict.model import ModelConfig
    from rtcjax.predict.train import TrainConfig, train
    from rtcjax.sweep.spec import load_spec

    root = Path(__file__).resolve().parents[2]
    ch4 = load_spec(root / "experiments" / "sweeps" / "ch4_warehouse.toml")
    script = (root / "experiments" / "ch4_warehouse.py").read_text()
    planners = re.search(r'"--planners", default="([^"]+)"', script).group(1).split(",")
    assert sorted({c.label.split()[0] for c in ch4.cells}) == sorted(planners)       # the script's grid
    assert {(c.config["robots"], c.config["orders"], c.config["time_limit"]) for c in ch4.cells} == {(6, 50, 180.0)}
    assert len(ch4.cells) == len(planners) * 2
    # ch5 names its predictors relative to itself: train tiny ones where it looks
    text = (root / "experiments" / "sweeps" / "ch5_fleet.toml").read_text()
    here = tmp_path / "experiments" / "sweeps"
    here.mkdir(parents=True)
    with pytest.raises(SpecError, match="no predictor here"):
        parse(text, here)
    x = np.random.default_rng(0).uniform(0, 500, (200, 10))
    for kind in ("auto", "human"):
        train(Dataset(x, x[:, 7], np.arange(200) // 4), tmp_path / "results" / "predictor", kind, ModelConfig(),
              TrainConfig(epochs=2, seed=0))
    ch5 = parse(text, here)
    assert len(ch5.cells) == 2 * 5 * 3 and {c.config["robots"] for c in ch5.cells} == {1, 5, 10, 20, 30}
    assert {c.config["predictor"] for c in ch5.cells if c.config["planner"] == "pgf"} == {str(tmp_path / "results" / "predictor")}
    assert {c.config["predictor"] for c in ch5.cells if c.config["planner"] != "pgf"} == {None}


def test_a_scene_folder_keys_the_same_wherever_it_lies(tmp_path):
    text = 'kind = "solve"\n[grid]\nplanners = "autonomous"\nscenes = ["scenes"]\n'
    keys = []
    for where in ("a", "b"):
        (tmp_path / where / "scenes").mkdir(parents=True)
        write_json(tmp_path / where / "scenes" / "s.json", scene_dict([cyl("goal", 0.5, 0.0)]))
        keys.append([c.key for c in parse(text, tmp_path / where).cells])
    assert keys[0] == keys[1]
    with pytest.raises(SpecError, match="listed twice"):
        parse(text.replace('["scenes"]', '["scenes", "scenes/s.json"]'), tmp_path / "a")


def test_keys_survive_warehouse_fields_added_later():
    # the keys BASE's cells had before gate_minima existed (b73784a): a sweep begun then resumes as the same sweep
    assert sorted(c.key for c in parse(BASE).cells) == [
        "18f40c281f636e4a", "4028a5d8b8e68706", "8d5ca6f66f122ef6", "95f5677c3a6b507f", "98b92ae64dc0bdc1",
        "99578018be6a13a8", "b50aa245c1558b60", "b57b4a2264bb4da3"]
    assert all("gate_minima" not in c.config and "max_help" not in c.config for c in parse(BASE).cells)


def test_a_warehouse_sweep_names_its_cost_preset_and_keeps_the_old_keys_without():
    ch5 = parse('costs = "ch5"\n' + BASE)
    assert {c.config["costs"] for c in ch5.cells} == {"ch5"}
    assert not {c.key for c in ch5.cells} & {c.key for c in parse(BASE).cells}
    assert all("costs" not in c.config for c in parse(BASE).cells)   # ch4, the default, is left out of the key
    with pytest.raises(SpecError, match="unknown cost preset 'ch9'"):
        parse('costs = "ch9"\n' + BASE)
    with pytest.raises(SpecError, match="costs: expected a string"):
        parse("costs = 5\n" + BASE)
    with pytest.raises(SpecError, match="only a warehouse sweep takes it"):
        parse('kind = "solve"\ncosts = "ch5"\n[grid]\nplanners = ["autonomous"]\npresets = ["ch4"]\n')
