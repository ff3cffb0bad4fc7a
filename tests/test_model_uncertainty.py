"""Training on what the data allows: plausible robots drawn from a fit's intervals, one per
episode, through the same dynamics in the scalar and the batch path."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from benchmarks.bench_identify import TRUTHS, simulated_fires
from lcn_core.errors import ConfigError
from lcn_core.identification.fit import identify
from lcn_core.identification.uncertainty import plausible_models
from lcn_core.sim.env import SwimmerEnv
from lcn_core.sim.motion import LEGS, MotionEnsemble, MotionModel, load_motion, normal_model
from lcn_core.sim.vector_env import SwimmerVectorEnv


def _stepper(advance: float) -> MotionModel:
    """A robot whose middle leg advances exactly ``advance`` and whose side legs turn 30 degrees."""
    legs = {
        leg: {"pre_turn_deg": (0.0, 0.0), "advance": (0.0, 0.0), "post_turn_deg": (0.0, 0.0)} for leg in LEGS
    }
    legs["left"]["pre_turn_deg"], legs["right"]["pre_turn_deg"] = (-30.0, 4.0), (30.0, 4.0)
    legs["middle"]["advance"] = (advance, 0.0)
    return normal_model(legs, name=f"steps {advance}")


def _fit(seed: int = 3, fires: int = 300) -> dict:
    return identify(
        simulated_fires(TRUTHS["drift -25 on forward"], fires, np.random.default_rng(seed))
    ).model_dict()


def test_each_env_moves_by_the_variant_drawn_at_its_reset():
    ensemble = MotionEnsemble(_stepper(15.0), (_stepper(10.0), _stepper(30.0)))
    env = SwimmerVectorEnv(num_envs=400, stage=4, model=ensemble, reset_mode="clean")
    env.reset(seed=1)
    start = np.stack([env.x, env.y], axis=1).copy()
    env.step(np.ones(400, np.int64))
    moved = np.hypot(env.x - start[:, 0], env.y - start[:, 1])
    assert moved == pytest.approx(np.where(env.variant == 0, 10.0, 30.0))
    assert 150 < (env.variant == 1).sum() < 250  # both robots, about evenly


def test_the_scalar_and_batch_paths_run_the_same_ensemble_episodes():
    ensemble = plausible_models(_fit(), 5, seed=2)
    scalar = gym.wrappers.TimeLimit(SwimmerEnv(stage=4, model=ensemble), 20)
    vector = SwimmerVectorEnv(num_envs=1, stage=4, model=ensemble)
    obs, _ = scalar.reset(seed=11)
    assert np.array_equal(obs, vector.reset(seed=11)[0][0])
    actions = np.random.default_rng(0).integers(0, 3, 1500)
    variants = set()
    for action in actions:
        got = vector.step(np.array([action]))
        step = scalar.step(int(action))
        if step[2] or step[3]:
            variants.add(scalar.unwrapped._variant)
            expected, _ = scalar.reset()
        else:
            expected = step[0]
        assert np.array_equal(expected, got[0][0])  # bit for bit, episode ends and resets included
    assert len(variants) == 5


def test_an_ensemble_of_one_is_the_model_itself():
    model = TRUTHS["weak left leg"]
    one = SwimmerVectorEnv(num_envs=64, stage=4, model=MotionEnsemble(model, (model,)))
    plain = SwimmerVectorEnv(num_envs=64, stage=4, model=model)
    a, b = one.reset(seed=5)[0], plain.reset(seed=5)[0]
    for _ in range(60):
        assert np.array_equal(a, b)
        actions = np.random.default_rng(len(a)).integers(0, 3, 64)
        a, b = one.step(actions)[0], plain.step(actions)[0]


def test_plausible_models_spread_as_the_fit_is_uncertain():
    fit = _fit()
    ensembles = [plausible_models(fit, 250, seed=seed) for seed in range(16)]
    assert ensembles[0].nominal == MotionModel.from_dict(fit)
    variants = [m for ensemble in ensembles for m in ensemble.variants]
    drift = fit["intervals"]["middle"]["post_turn_deg"]
    means = np.array([m.middle.post_turn_deg.mean for m in variants])
    sds = np.array([m.middle.post_turn_deg.sd for m in variants])
    # the draws' central 95 % is the fit's interval, for the mean and the (skewed) sd
    assert np.quantile(means, [0.025, 0.975]) == pytest.approx(drift["mean_ci95"], abs=0.15)
    assert np.quantile(sds, [0.025, 0.975]) == pytest.approx(drift["sd_ci95"], abs=0.15)
    few = _fit(fires=45)["intervals"]["middle"]["post_turn_deg"]
    spread = lambda f: f["mean_ci95"][1] - f["mean_ci95"][0]  # noqa: E731
    assert spread(few) > 2 * spread(drift)  # fewer fires, wider intervals, more varied robots
    # a side leg that does not advance: no turn after, so none drawn
    assert all(m.left.post_turn_deg.kind == "point" for m in variants)
    assert all(math.isfinite(m.right.pre_turn_deg.mean) for m in variants)


def test_an_ensemble_file_round_trips_and_a_model_without_intervals_is_refused(tmp_path):
    ensemble = plausible_models(_fit(), 3, seed=1)
    path = tmp_path / "ensemble.json"
    path.write_text(json.dumps(ensemble.to_dict()))
    assert load_motion(path) == ensemble
    assert SwimmerEnv(stage=4, model=str(path)).config.motion == ensemble
    with pytest.raises(ConfigError, match=r"^model_samples: needs a model with the fit's intervals"):
        plausible_models(TRUTHS["weak left leg"].to_dict(), 4)
    with pytest.raises(ConfigError, match=r"^model_samples: must be in \[1, 256\]; got 0"):
        plausible_models(_fit(), 0)


def test_a_training_spec_draws_its_robots_once_and_the_same_each_time():
    from app.jobs.specs import TrainSpec, registry_config

    fit = _fit()
    spec = TrainSpec(stage=4, steps=1000, model=fit, model_samples=8, seed=3)
    motion = spec.plan().curriculum.stages[0].motion
    assert isinstance(motion, MotionEnsemble) and len(motion.variants) == 8
    assert spec.plan().curriculum.stages[0].motion == motion  # the worker's plan is the API's
    assert TrainSpec(stage=4, steps=1000, model=fit, model_samples=8, seed=4).plan() != spec.plan()
    resolved = registry_config(spec)["resolved"]["curriculum"]["stages"][0]["motion"]
    assert len(resolved["variants"]) == 8  # the run records every robot it trained on
    with pytest.raises(
        ConfigError, match=r"^model_samples: needs a model from an identification \(model or model_run\)"
    ):
        TrainSpec(stage=4, steps=1000, model_samples=8).plan()
