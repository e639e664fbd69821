"""The chapter-5 predictor: features from a hand-written log, learning a known rule, orbax checkpoints, resume."""

from __future__ import annotations

import json
import shutil

import jax
import numpy as np
import pytest

from rtcjax.predict.features import FEATURES, Dataset, build, split
from rtcjax.predict.model import ModelConfig
from rtcjax.predict.train import Predictor, PredictorError, TrainConfig, train


def it(order, i, reach, force=0.0, blocker=0.0, total=None, n=20):
    return {"v": 1, "type": "iteration", "robot": 0, "order": order, "iteration": i, "n_objects": n, "reach": reach,
            "push": 0.0, "outside": 0.0, "force": force, "static": 0.0, "blocker": blocker,
            "total": reach + force + blocker if total is None else total}


def log():
    """Order 7: 14 iterations, reach 1000 − 10 i, force i, a help request at iteration 3 of order 8."""
    ev = [it(7, i, 1000 - 10 * i, force=i) for i in range(1, 15)]
    ev += [it(8, i, 500.0, blocker=450.0) for i in range(1, 16)]
    ev.append({"v": 1, "type": "request", "robot": 1, "order": 8, "reason": "local-minimum", "iteration": 3, "t_s": 1.0})
    ev.append({"v": 1, "type": "answer", "robot": 1, "order": 8, "human_s": 2.0, "queued_s": 0.0, "t_s": 3.0})
    return ev


def test_feature_rows_from_a_hand_written_log():
    ds = build([log()])
    # order 7: i = 3 … 4 have i − 2 and i + 10 (≤ 14); order 8 has a request at 3, so only i ≥ 14 would be clear: none
    assert ds.x.shape == (2, len(FEATURES))
    np.testing.assert_array_equal(ds.x[0], [20, 990, 1, 0, 980, 2, 0, 970, 3, 0])
    np.testing.assert_array_equal(ds.y, [(1000 - 130) + 13, (1000 - 140) + 14])
    hum = build([log()], human=True)
    np.testing.assert_array_equal(hum.x, [[20, 500, 0, 450, 500, 0, 450, 500, 0, 450]])
    np.testing.assert_array_equal(hum.y, [950.0])


def test_help_by_reason_and_autonomous_rows_at_local_minima_only():
    """``reasons`` keeps the helps of those requests; ``stuck_only`` the autonomous rows where the planner was stuck."""
    ev = log()   # order 8's help came from a local-minimum request at iteration 3
    assert len(build([ev], human=True, reasons={"local-minimum"}).y) == 1
    assert len(build([ev], human=True, reasons={"sampled"}).y) == 0
    stuck = [{**e, "stuck": e["type"] == "iteration" and e["order"] == 7 and e["iteration"] == 4} for e in ev]
    all_rows, at_minima = build([stuck]), build([stuck], stuck_only=True)
    assert len(all_rows.y) == 2 and len(at_minima.y) == 1
    np.testing.assert_array_equal(at_minima.x, all_rows.x[1:])   # the row of iteration 4
    assert len(build([ev], stuck_only=True).y) == 0   # a log without the field: no iteration was stuck


def test_an_order_solved_before_the_horizon_has_its_final_cost_as_target_and_a_refused_bid_is_no_help():
    ev = [it(9, i, 800 - 100 * i) for i in range(1, 7)]          # solved at iteration 6 (total 200 → its plan)
    assert len(build([ev]).y) == 0                                  # no outcome: the cost 10 on is unknown
    ev.append({"v": 1, "type": "outcome", "robot": 0, "order": 9, "success": True})
    ds = build([ev])
    np.testing.assert_array_equal(ds.x[:, 7], [500, 400, 300, 200])   # rows i = 3 … 6
    np.testing.assert_array_equal(ds.y, [200.0] * 4)
    failed = [e if e["type"] != "outcome" else {**e, "success": False} for e in ev]
    assert len(build([failed]).y) == 0
    bid = {"v": 1, "type": "request", "robot": 0, "order": 9, "reason": "gain", "iteration": 4, "t_s": 1.0}
    answer = {"v": 1, "type": "answer", "robot": 0, "order": 9, "human_s": 2.0, "queued_s": 0.0, "t_s": 3.0}
    # a bid still open when the log ends: no help given, but no autonomous stretch either
    assert len(build([ev + [bid]], human=True).y) == 0 and len(build([ev + [bid]]).y) == 0
    assert len(build([ev + [bid, answer]], human=True).y) == 1 and len(build([ev + [bid, answer]]).y) == 0
    # refused as it is logged by a robot that planned on while it bid: at the iteration its window closed, not 4
    refused = {"v": 1, "type": "refused", "robot": 0, "order": 9, "iteration": 5, "waited_s": 2.0}
    assert len(build([ev + [bid, refused]], human=True).y) == 0 and len(build([ev + [bid, refused]]).y) == 4


def test_an_order_a_resume_restarted_gives_rows_of_its_last_attempt_only():
    """A part ended mid-order at iteration 14 (total 1000 − 10 i); the next part ran it again from scratch and
    solved it at iteration 6 (total 800 − 100 i). Mixed, iterations 7 … 14 of the aborted attempt would stand in for
    the new attempt's future and a help request of the aborted attempt would block its rows."""
    part = lambda n: {"v": 1, "type": "part", "part": n, "orders_done": 0}  # noqa: E731
    aborted = [it(9, i, 1000 - 10 * i) for i in range(1, 15)]
    aborted.append({"v": 1, "type": "request", "robot": 0, "order": 9, "reason": "local-minimum", "iteration": 4,
                    "t_s": 1.0})
    aborted.append({"v": 1, "type": "stopped", "robot": 0, "order": 9, "start_s": 0.0, "t_s": 9.0})
    final = [it(9, i, 800 - 100 * i) for i in range(1, 7)] + [{"v": 1, "type": "outcome", "robot": 0, "order": 9,
                                                                "success": True}]
    ds = build([[part(0), *aborted, part(1), *final]])
    alone = build([final])
    np.testing.assert_array_equal(ds.x, alone.x)
    np.testing.assert_array_equal(ds.y, [200.0] * 4)
    # a log written before ``part`` events existed is one part: the two attempts stay mixed (no row is dropped)
    assert len(build([[*aborted, *final]]).y) != len(ds.y)


def push_it(order, i, push, task="push"):
    e = it(order, i, 0.0, total=push)
    e.update(push=push, **({"task": task} if task else {}))
    return e


@pytest.mark.parametrize("tagged", [True, False])
def test_a_push_tasks_iterations_are_no_goal_cost_and_time_spent_pushing_does_not_lower_it(tagged):
    """Help at goal iteration 3; iterations 4–8 plan the push (their own, larger costs), the goal resumes at 9."""
    ev = [it(5, i, 600.0) for i in (1, 2, 3)]
    ev += [push_it(5, i, 900.0 + i, "push" if tagged else None) for i in range(4, 9)]
    ev += [it(5, i, 300.0 - 10 * i) for i in range(9, 16)]
    for e in ev:
        if tagged and e.get("task") is None:
            e["task"] = "goal"
    ev.append({"v": 1, "type": "request", "robot": 0, "order": 5, "reason": "sampled", "iteration": 3, "t_s": 1.0})
    ev.append({"v": 1, "type": "answer", "robot": 0, "order": 5, "human_s": 2.0, "queued_s": 0.0, "t_s": 3.0})
    hum = build([ev], human=True)
    np.testing.assert_array_equal(hum.x, [[20, 600, 0, 0, 600, 0, 0, 600, 0, 0]])
    np.testing.assert_array_equal(hum.y, [300.0 - 130])               # the goal total at 13, never a push's 900 +
    # help whose push is still running 10 iterations on: the goal cost is the one before the push (no gain)
    late = [e for e in ev if not (e["type"] == "iteration" and 9 <= e["iteration"] <= 13)]
    late += [push_it(5, i, 950.0, "push" if tagged else None) for i in range(9, 14)]
    np.testing.assert_array_equal(build([late], human=True).y, [600.0])
    # a request made while pushing is no goal-task row; a log that stops before i + 10 gives none either
    assert len(build([ev + [{**ev[-1], "iteration": 6}]], human=True).y) == 1
    assert len(build([[e for e in ev if e["type"] != "iteration" or e["iteration"] < 12]], human=True).y) == 0


def test_lines_out_of_order_give_the_same_rows():
    ev = log()
    shuffled = [ev[i] for i in np.random.default_rng(0).permutation(len(ev))]
    a, b = build([ev]), build([shuffled])
    order = np.lexsort(b.x.T)
    np.testing.assert_array_equal(a.x[np.lexsort(a.x.T)], b.x[order])


def test_the_split_keeps_each_problem_on_one_side():
    ds = Dataset(np.zeros((100, 10)), np.zeros(100), np.repeat(np.arange(10), 10))
    tr, va = split(ds, 0.2, seed=3)
    assert set(tr.groups).isdisjoint(va.groups) and len(set(va.groups)) == 2 and len(tr.y) + len(va.y) == 100


def synthetic(m=1500, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (m, 10))
    x[:, 0] = 20
    y = 300 * x[:, 7] + 100 * x[:, 8] ** 2 + 50
    return Dataset(x, y, np.arange(m) // 5)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("pred")
    meta = train(synthetic(), out, "auto", ModelConfig(), TrainConfig(epochs=25, patience=25, seed=1))
    return out, meta


def test_the_model_learns_a_known_rule(trained):
    out, meta = trained
    ds = synthetic()
    assert meta["rmse_val"] < 0.1 * ds.y.std()          # ~90 cost units of spread → under 9
    p = Predictor(out / "auto")
    assert np.sqrt(np.mean((p(ds.x) - ds.y) ** 2)) < 0.1 * ds.y.std()


def test_checkpoint_round_trip_is_bit_exact_and_resume_gives_the_same_parameters(trained, tmp_path):
    out, meta = trained
    a = Predictor(out / "auto")
    b = Predictor(out / "auto")
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # the same training interrupted after 7 epochs and resumed ends with the same parameters
    cfg = TrainConfig(epochs=25, patience=25, seed=1)
    train(synthetic(), tmp_path, "auto", ModelConfig(), cfg, stop_after=7)
    assert json.loads((tmp_path / "auto" / "meta.json").read_text())["finished"] is False
    again = train(synthetic(), tmp_path, "auto", ModelConfig(), cfg)
    assert again["epochs_run"] == meta["epochs_run"] and again["rmse_val"] == meta["rmse_val"]
    c = Predictor(tmp_path / "auto")
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(c.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_damaged_missing_or_foreign_checkpoint_is_one_clear_error(trained, tmp_path):
    out, _ = trained
    with pytest.raises(PredictorError, match="meta.json missing"):
        Predictor(tmp_path / "nothing")
    bad = tmp_path / "bad"
    shutil.copytree(out / "auto", bad)
    meta = json.loads((bad / "meta.json").read_text())
    (bad / "meta.json").write_text(json.dumps({**meta, "schema": 99}))
    with pytest.raises(PredictorError, match="feature schema 99"):
        Predictor(bad)
    (bad / "meta.json").write_text(json.dumps(meta))
    for f in (bad / "ckpt").rglob("*"):
        if f.is_file() and f.stat().st_size > 0:
            f.write_bytes(b"\0" * 10)
    with pytest.raises(PredictorError, match="damaged checkpoint|no saved step"):
        Predictor(bad)
    with pytest.raises(PredictorError, match="cannot resume"):
        train(synthetic(), tmp_path, "bad", ModelConfig(), TrainConfig(epochs=30, seed=1))


def test_a_predictor_refuses_object_counts_it_was_not_trained_on(trained):
    out, _ = trained
    x = synthetic(10).x
    x[:, 0] = 10
    with pytest.raises(PredictorError, match=r"trained on scenes of \[20\] objects, not \[10\]"):
        Predictor(out / "auto")(x)


def test_an_epoch_steps_once_per_batch_in_the_permutations_order_the_short_last_batch_included(tmp_path):
    """One epoch of `train` (all batches in one device call) equals the plain loop over the shuffled batches."""
    import jax.numpy as jnp
    import optax

    from rtcjax.predict.model import base, make
    from rtcjax.predict.train import _norm

    ds, mc, cfg = synthetic(m=160), ModelConfig(dropout=0.1), TrainConfig(epochs=1, patience=1, seed=2)
    train(ds, tmp_path, "auto", mc, cfg)
    tr, _ = split(ds, cfg.val_fraction, cfg.seed)
    assert len(tr.y) % cfg.batch, "the test needs a short last batch"
    norm, model, key = _norm(tr, mc.residual), make(mc), jax.random.PRNGKey(cfg.seed)
    params = model.init(jax.random.fold_in(key, 1), jnp.zeros((1, len(FEATURES))))["params"]
    tx = optax.adam(cfg.lr)
    opt = tx.init(params)
    zx = ((tr.x - norm["x_mean"]) / norm["x_std"]).astype(np.float32)
    zy = ((tr.y - np.asarray(base(tr.x, mc.residual)) - norm["y_mean"]) / norm["y_std"]).astype(np.float32)
    ke = jax.random.fold_in(key, 1000)
    perm = np.asarray(jax.random.permutation(ke, len(zy)))
    for b, lo in enumerate(range(0, len(perm), cfg.batch)):
        idx = perm[lo: lo + cfg.batch]

        def loss(p, idx=idx, b=b):
            pred = model.apply({"params": p}, zx[idx], train=True, rngs={"dropout": jax.random.fold_in(ke, b)})
            return jnp.mean((pred - zy[idx]) ** 2)

        upd, opt = tx.update(jax.grad(loss)(params), opt, params)
        params = optax.apply_updates(params, upd)
    got = Predictor(tmp_path / "auto").params   # after one epoch the best are the last
    for x, y in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(got)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6)
