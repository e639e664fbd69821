"""A warehouse plans with the cost weights it names (`WarehouseConfig.costs`: ch4, or the thesis's ch. 5), and a
PGF predictor, whose features and targets are costs, serves only fleets that price trajectories the same way."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcjax.fleet.warehouse import WarehouseConfig, WarehouseError, planner_config, run_warehouse
from rtcjax.optim.costs import CostConfig
from rtcjax.predict.features import Dataset
from rtcjax.predict.model import ModelConfig
from rtcjax.predict.train import Gain, Predictor, PredictorError, TrainConfig, train


def test_the_planner_of_a_warehouse_uses_its_cost_preset():
    assert planner_config(WarehouseConfig()).cost == CostConfig.preset("ch4")
    ch5 = planner_config(WarehouseConfig(preset="ch5", costs="ch5")).cost
    assert ch5 == CostConfig.preset("ch5") and ch5.w_blocker == 450.0 and ch5.success_threshold == 20.0
    with pytest.raises(WarehouseError, match="unknown cost preset 'ch6'"):
        WarehouseConfig(costs="ch6")


def _predictors(folder, costs_auto="ch4", costs_human="ch4"):
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 500, (200, 10))
    x[:, 0] = 20
    for kind, costs in (("auto", costs_auto), ("human", costs_human)):
        train(Dataset(x, x[:, 7], np.arange(200) // 4), folder, kind, ModelConfig(), TrainConfig(epochs=2, seed=0),
              costs=costs)


def test_a_predictor_trained_on_other_costs_is_refused_before_anything_is_written(tmp_path):
    _predictors(tmp_path / "pred")
    assert Gain(tmp_path / "pred").costs == "ch4"
    cfg = WarehouseConfig(robots=1, orders=1, preset="ch5", planner="pgf", predictor=str(tmp_path / "pred"),
                          costs="ch5", backend="native")
    with pytest.raises(WarehouseError, match="trained on runs with ch4 costs; this warehouse plans with ch5 costs"):
        run_warehouse(cfg, tmp_path / "w")
    assert not (tmp_path / "w").exists()


def test_predictors_of_two_cost_presets_are_not_one_gain(tmp_path):
    _predictors(tmp_path / "pred", "ch4", "ch5")
    with pytest.raises(PredictorError, match="φ_auto was trained on ch4 costs, φ_human on ch5"):
        Gain(tmp_path / "pred")


def test_a_checkpoint_from_before_the_option_reads_as_ch4(tmp_path):
    _predictors(tmp_path / "pred", "ch5", "ch5")
    meta_file = tmp_path / "pred" / "auto" / "meta.json"
    meta = json.loads(meta_file.read_text())
    assert meta["costs"] == "ch5"
    del meta["costs"]
    meta_file.write_text(json.dumps(meta))
    assert Predictor(tmp_path / "pred" / "auto").costs == "ch4"


def test_a_sweep_refuses_a_predictor_of_other_costs_with_the_warehouses_words(tmp_path):
    from rtcjax.sweep.spec import SpecError, parse

    _predictors(tmp_path / "pred")
    text = (f'kind = "warehouse"\nbackend = "native"\npredictor = "{tmp_path / "pred"}"\ncosts = "{{}}"\n'
            '[grid]\nplanners = ["pgf"]\nrobots = [1]\norders = 1\nseeds = [0]\npresets = ["ch5"]\n')
    assert {c.config.get("costs", "ch4") for c in parse(text.format("ch4")).cells} == {"ch4"}   # ch4: the old keys
    with pytest.raises(SpecError, match="trained on runs with ch4 costs; this sweep plans with ch5 costs"):
        parse(text.format("ch5"))
    with pytest.raises(WarehouseError, match="trained on runs with ch4 costs; this warehouse plans with ch5 costs"):
        run_warehouse(WarehouseConfig(robots=1, orders=1, preset="ch5", planner="pgf", predictor=str(tmp_path / "pred"),
                                      costs="ch5", backend="native"), tmp_path / "w")
    assert Gain(tmp_path / "pred", costs="ch4").costs == "ch4"
