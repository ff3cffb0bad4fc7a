"""The simulator: gymnasium API, the thesis's math, scalar-batch agreement, seeding, errors."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lcn_core  # noqa: F401  (registers LCNSwimmer-v0)
from lcn_core.errors import ConfigError
from lcn_core.sim import SIX_TARGETS, RandomTargets, SwimmerEnv, TargetCycle, batch, dynamics, make_config
from lcn_core.sim.dynamics import wrap_angle
from lcn_core.sim.rewards import REWARD_PRESETS, RewardSpec
from tests.matlab_port import RobotEnvironment

STAGES = (1, 2, 3, 4)


def make_vec(num_envs: int, **kwargs):
    return gym.make_vec("LCNSwimmer-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


# -- gymnasium API -----------------------------------------------------------------------------
@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("reward", ["thesis-code", "thesis-text"])
@pytest.mark.parametrize("reset_mode", ["thesis", "clean"])
def test_check_env_passes_without_warnings(stage, reward, reset_mode):
    env = gym.make(
        "LCNSwimmer-v0", stage=stage, reward=reward, reset_mode=reset_mode, render_mode="rgb_array"
    ).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_check_env_forward_noise_before():
    check_env(gym.make("LCNSwimmer-v0", stage=4, forward_noise="before", render_mode="rgb_array").unwrapped)


def test_make_with_documented_arguments():
    env = gym.make(
        "LCNSwimmer-v0",
        stage=3,
        reward="thesis-text",
        reset_mode="clean",
        target=(250, 450),
        max_episode_steps=20,
        render_mode="rgb_array",
    )
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == (7,)
    assert info["target"] == (250.0, 450.0)
    assert env.observation_space.contains(obs)
    frame = env.render()
    assert frame.shape == (500, 500, 3) and frame.dtype == np.uint8


# -- the thesis's math --------------------------------------------------------------------------
def test_reset_pre_step_hand_computed():
    obs, _ = SwimmerEnv().reset(seed=0)
    # one forward step of 20 from (150, 200) along (-sin(-45), cos(-45))
    x = 150 + 20 * math.sqrt(0.5)
    y = 200 + 20 * math.sqrt(0.5)
    d = math.hypot(150 - x, 400 - y)
    assert obs[2] == pytest.approx(x, abs=1e-4) and obs[3] == pytest.approx(y, abs=1e-4)
    assert obs[0] == pytest.approx(d, abs=1e-4)
    # heading (0.7071, 0.7071), target vector (-14.14, 185.86): the target is anticlockwise
    heading = np.array([math.sqrt(0.5), math.sqrt(0.5)])
    v2 = np.array([150 - x, 400 - y])
    expected = -math.degrees(math.acos(heading @ v2 / np.linalg.norm(v2)))
    assert obs[1] == pytest.approx(expected, abs=1e-4)
    assert expected < 0


def test_first_steps_hand_computed():
    env = SwimmerEnv(reset_mode="clean")
    env.reset(seed=0)
    # anticlockwise: a = -20, no move: r1 = 0; angle to (150, 400) from (150, 200) is 20 -> +1; -1
    _, reward, *_ = env.step(2)
    assert env.pose == (150.0, 200.0, -20.0)
    assert reward == 0.0
    # anticlockwise again: a = 5, heading (-sin 5, cos 5); angle is -5 (target clockwise) -> +1
    obs, reward, *_ = env.step(2)
    assert obs[1] == pytest.approx(5.0, abs=1e-5)
    assert reward == 0.0
    # forward 20 along (-sin 5, cos 5); closer: 5 + 1 - 1
    _, reward, *_ = env.step(1)
    x, y, a = env.pose
    assert x == pytest.approx(150 - 20 * math.sin(math.radians(5)), abs=1e-12)
    assert y == pytest.approx(200 + 20 * math.cos(math.radians(5)), abs=1e-12)
    assert a == 5.0 and reward == 5.0


@pytest.mark.parametrize("reset_mode", ["thesis", "clean"])
@pytest.mark.parametrize("seed", range(6))
def test_matches_literal_port_of_program_2(reset_mode, seed):
    rng = np.random.default_rng(seed)
    port = RobotEnvironment()
    env = SwimmerEnv(stage=1, reset_mode=reset_mode)
    ours, _ = env.reset(seed=seed)
    theirs = port.reset(pre_step=reset_mode == "thesis")
    for _ in range(60):
        assert env.pose == pytest.approx((port.x, port.y, port.rob_rot_ang), abs=1e-9)
        assert ours[0] == pytest.approx(theirs[0], abs=1e-4)
        assert ours[1] == pytest.approx(theirs[1], abs=1e-4)
        assert ours[4] == pytest.approx(wrap_angle(theirs[4]), abs=1e-4)
        action = int(rng.integers(0, 3))
        ours, reward, terminated, _, info = env.step(action)
        theirs, their_reward, done = port.step(action + 1)
        assert reward == their_reward and terminated == done
        if done:
            assert info["termination"] == ("boundary" if not port.is_in_circle else "target")
            break


def test_reward_presets_differ_only_in_angle_term():
    code = SwimmerEnv(reward="thesis-code", reset_mode="clean")
    text = SwimmerEnv(reward="thesis-text", reset_mode="clean")
    code.reset(seed=0), text.reset(seed=0)
    # rotate away from the target: |angle| grows past 25 -> bad angle term
    for _ in range(2):
        _, rc, *_ = code.step(0)
        _, rt, *_ = text.step(0)
    assert (rc, rt) == (0 - 5 - 1, 0 - 10 - 1)


def test_potential_reward_hand_computed():
    """Clean start (150, 200) at -45 deg, target (150, 400): d = 200 and angle 45 before any step."""
    env = SwimmerEnv(reward="potential", reset_mode="clean", target=(150, 400))
    env.reset(seed=0)
    _, reward, *_ = env.step(2)  # a turn leaves d at 200: 0.05 * (200 - 0.95 * 200) = 0.5
    assert reward == pytest.approx(0.5, abs=1e-12)
    env.step(2)  # a = 5: nearly facing the target
    d_before = env.unwrapped._d
    _, reward, *_ = env.step(1)
    d_after = env.unwrapped._d
    assert d_after < d_before
    assert reward == pytest.approx(0.05 * (d_before - 0.95 * d_after), abs=1e-12)


def test_potential_shaping_telescopes_with_gamma_one():
    """With potential_gamma = 1 the shaping sums to potential * (d0 - d_end): a successful
    episode scores at_target + potential * d0 whatever the path (Ng et al.'s invariance)."""
    spec = replace(REWARD_PRESETS["potential"], potential_gamma=1.0)
    env = SwimmerEnv(stage=4, reward=spec)
    rng = np.random.default_rng(3)
    successes = 0
    for episode in range(300):
        obs, _ = env.reset(seed=episode)
        d0, total = float(env._d), 0.0
        for _ in range(60):
            angle = obs[1]
            action = 1 if abs(angle) < 45 or rng.random() < 0.2 else (0 if angle > 0 else 2)
            obs, reward, terminated, _, info = env.step(action)
            total += reward
            if terminated:
                break
        if info["is_success"]:
            successes += 1
            assert total == pytest.approx(spec.at_target + spec.potential * d0, abs=1e-9)
    assert successes > 200


def test_bad_potential_gamma_names_the_field():
    with pytest.raises(ConfigError, match=r"^potential_gamma: must be in \[0, 1\]; got 1.5$"):
        RewardSpec(potential=0.05, potential_gamma=1.5)


@pytest.mark.parametrize("stage", (1, 4))
def test_potential_reward_scalar_and_batch_identical(stage):
    single = gym.make("LCNSwimmer-v0", stage=stage, reward="potential", max_episode_steps=20)
    vector = make_vec(1, stage=stage, reward="potential", max_episode_steps=20)
    rng = np.random.default_rng(stage)
    single.reset(seed=5)
    vector.reset(seed=5)
    rewards = set()
    for _ in range(1500):
        action = int(rng.integers(0, 3))
        _, reward, terminated, truncated, _ = single.step(action)
        _, vreward, *_ = vector.step(np.array([action]))
        assert reward == vreward[0]
        rewards.add(round(reward, 6))
        if terminated or truncated:
            single.reset()
    assert len(rewards) > 100  # the potential term varies with every step


def test_boundary_and_target_endings():
    env = SwimmerEnv(reset_mode="clean", target=(150, 400))
    env.reset(seed=0)
    for _ in range(2):
        env.step(2)  # face (almost) straight up: a = 5
    rewards, info = [], {}
    for _ in range(20):
        _, reward, terminated, _, info = env.step(1)
        rewards.append(reward)
        if terminated:
            break
    assert info["termination"] == "target" and info["is_success"] and rewards[-1] == 100.0
    env.reset()
    for _ in range(6):
        env.step(0)  # a = -195: heading down and slightly left
    for _ in range(30):
        _, reward, terminated, _, info = env.step(1)
        if terminated:
            break
    assert info["termination"] == "boundary" and not info["is_success"] and reward == -100.0


def test_time_limit_truncates_at_max_episode_steps():
    for limit in (20, 50):
        env = gym.make("LCNSwimmer-v0", max_episode_steps=limit)
        env.reset(seed=0)
        for _step in range(1, limit + 1):
            _, _, terminated, truncated, info = env.step(0)  # spin in place
            assert not terminated
        assert truncated and info["termination"] is None and info["steps"] == limit


def test_observation_angle_wrapped_dynamics_unwrapped():
    env = SwimmerEnv(reset_mode="clean")
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(2)
    assert env.pose[2] == -45.0 + 20 * 25.0
    assert obs[4] == pytest.approx(wrap_angle(455.0)) and -180 <= obs[4] < 180


# -- noise stages --------------------------------------------------------------------------------
def test_stage_noise_ranges():
    for stage in (2, 3, 4):
        env = SwimmerEnv(stage=stage, reset_mode="clean")
        env.reset(seed=stage)
        turns = []
        for _ in range(2000):
            before = env.pose[2]
            env.step(0)
            turns.append(env.pose[2] - before)
        turns = np.array(turns)
        assert turns.max() <= 0 and turns.min() >= -90 and turns.mean() == pytest.approx(-45, abs=3)
    env = SwimmerEnv(stage=4, reset_mode="clean", target=(250, 250))
    env.reset(seed=0)
    drift = []
    for _ in range(3000):
        before = env.pose[2]
        _, _, terminated, _, _ = env.step(1)
        drift.append(env.pose[2] - before)
        if terminated:
            env.reset()
    drift = np.array(drift)
    assert -45 <= drift.min() < -30 and 30 < drift.max() <= 45 and abs(drift.mean()) < 2


def test_forward_noise_order_changes_the_move_direction():
    after = SwimmerEnv(stage=4, reset_mode="clean", forward_noise="after")
    before = SwimmerEnv(stage=4, reset_mode="clean", forward_noise="before")
    after.reset(seed=3), before.reset(seed=3)
    after.step(1), before.step(1)
    xa, ya, aa = after.pose
    xb, yb, ab = before.pose
    assert aa == ab  # same draws, same final angle
    assert (xa, ya) == pytest.approx((150 + 20 * math.sqrt(0.5), 200 + 20 * math.sqrt(0.5)))
    assert (xb, yb) == pytest.approx(
        (150 - 20 * math.sin(math.radians(ab)), 200 + 20 * math.cos(math.radians(ab)))
    )


# -- target schedules ----------------------------------------------------------------------------
def test_six_target_cycle_changes_every_99_episodes():
    env = SwimmerEnv(stage=3)
    seen = []
    env.reset(seed=0)
    seen.append(env.target)
    for _ in range(99 * 6):
        env.reset()
        seen.append(env.target)
    assert seen[0] == SIX_TARGETS[0] and seen[98] == SIX_TARGETS[0] and seen[99] == SIX_TARGETS[1]
    assert seen[99 * 6] == SIX_TARGETS[0]
    assert [seen[99 * i] for i in range(6)] == list(SIX_TARGETS)


def test_random_targets_every_50_inside_margin_and_away_from_start():
    env = SwimmerEnv(stage=4)
    targets = []
    env.reset(seed=5)
    targets.append(env.target)
    for _ in range(50 * 40 - 1):
        env.reset()
        targets.append(env.target)
    blocks = [targets[i : i + 50] for i in range(0, len(targets), 50)]
    assert all(len(set(block)) == 1 for block in blocks)
    assert len({block[0] for block in blocks}) == 40
    pts = np.array([block[0] for block in blocks])
    assert np.all(np.hypot(pts[:, 0] - 250, pts[:, 1] - 250) <= 220 + 1e-9)
    assert np.all(np.hypot(pts[:, 0] - 150, pts[:, 1] - 200) >= 60)


def test_random_targets_are_uniform_over_the_disc():
    rng = np.random.default_rng(0)
    spec = RandomTargets(min_start_distance=50.0001)
    pts = spec.sample(rng, 50_000, make_config().params)
    r = np.hypot(pts[:, 0] - 250, pts[:, 1] - 250) / 220
    # uniform in a disc: P(r < q) = q^2 (the start exclusion removes about 5% near one spot)
    assert np.mean(r < 0.5) == pytest.approx(0.25, abs=0.02)


def test_reset_option_target_for_one_episode():
    env = SwimmerEnv(stage=1)
    env.reset(seed=0, options={"target": (300, 300)})
    assert env.target == (300.0, 300.0)
    env.reset()
    assert env.target == (150.0, 400.0)


# -- scalar vs batch ------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("reset_mode", ["thesis", "clean"])
@pytest.mark.parametrize("forward_noise", ["after", "before"])
def test_scalar_and_batch_trajectories_identical(stage, reset_mode, forward_noise):
    kwargs = dict(stage=stage, reset_mode=reset_mode, forward_noise=forward_noise)
    single = gym.make("LCNSwimmer-v0", max_episode_steps=20, **kwargs)
    vector = make_vec(1, max_episode_steps=20, **kwargs)
    rng = np.random.default_rng(stage)
    obs, _ = single.reset(seed=11)
    vobs, _ = vector.reset(seed=11)
    episodes = 0
    for _ in range(1500):
        np.testing.assert_allclose(vobs[0], obs, rtol=1e-6, atol=1e-4)
        inner = single.unwrapped
        assert inner.pose == (vector.unwrapped.x[0], vector.unwrapped.y[0], vector.unwrapped.a[0])
        assert inner.target == (vector.unwrapped.xt[0], vector.unwrapped.yt[0])
        action = int(rng.integers(0, 3))
        obs, reward, terminated, truncated, info = single.step(action)
        vobs, vreward, vterm, vtrunc, vinfo = vector.step(np.array([action]))
        assert (reward, terminated, truncated) == (vreward[0], vterm[0], vtrunc[0])
        assert info["is_success"] == vinfo["is_success"][0]
        if terminated or truncated:
            np.testing.assert_allclose(vinfo["final_obs"][0], obs, rtol=1e-6, atol=1e-4)
            assert vinfo["_final_obs"][0]
            episodes += 1
            obs, _ = single.reset()
    assert episodes > 40


@pytest.mark.slow
@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("forward_noise", ["after", "before"])
def test_batch_math_equals_scalar_math_elementwise(stage, forward_noise):
    cfg = make_config(stage=stage, forward_noise=forward_noise, target="random")
    rng = np.random.default_rng(stage)
    n = 4000
    x, y = rng.uniform(10, 490, n), rng.uniform(10, 490, n)
    a = rng.uniform(-3000, 3000, n)
    xt, yt = rng.uniform(40, 460, n), rng.uniform(40, 460, n)
    actions = rng.integers(0, 3, n)
    u = rng.random((3, n))
    hx, hy = np.empty(n), np.empty(n)
    batch.headings(a, hx, hy)
    poses = []
    for i in range(n):
        h = dynamics.heading(a[i])
        assert h == (hx[i], hy[i])
        poses.append(dynamics.advance(x[i], y[i], a[i], *h, int(actions[i]), tuple(u[:, i]), cfg.plan()))
    batch.advance_envs(x, y, a, hx, hy, actions, u, batch.plan_arrays(cfg.plan()))
    xt[:5], yt[:5] = x[:5], y[:5]  # robot exactly on the target: angle 0
    expected = np.array(
        [(*p, *dynamics.measure(p[0], p[1], p[3], p[4], xt[i], yt[i])) for i, p in enumerate(poses)]
    )
    d, c, angle = np.empty(n), np.empty(n), np.empty(n)
    batch.measure_envs(x, y, hx, hy, xt, yt, d, c, angle)
    for column, got in enumerate((x, y, a, hx, hy, d, angle, c)):
        np.testing.assert_array_equal(got, expected[:, column])  # libm's acos on both paths
    assert np.all(angle[:5] == 0)
    # a step's angles come from numpy's arccos (batch.finish_angles): the last bit at most
    sign = np.where(angle < 0, -1.0, 1.0)
    stepped = np.empty(n)
    batch.finish_angles(c, sign, stepped, np.empty(n))
    np.testing.assert_allclose(stepped, expected[:, 6], rtol=0, atol=1e-12)
    assert np.all(stepped[:5] == 0)


def test_vector_env_same_step_autoreset():
    env = make_vec(64, stage=2, max_episode_steps=20)
    obs, _ = env.reset(seed=0)
    start = obs[0].copy()
    ended = 0
    for _ in range(40):
        obs, _reward, terminated, truncated, info = env.step(np.ones(64, dtype=np.int64))
        done = terminated | truncated
        np.testing.assert_array_equal(info["_final_obs"], done)
        if done.any():
            ended += int(done.sum())
            # ended envs restart from the (deterministic in stage 2) post-reset observation
            np.testing.assert_array_equal(obs[done], np.broadcast_to(start, (int(done.sum()), 7)))
            assert not np.array_equal(info["final_obs"][done], obs[done])
        np.testing.assert_array_equal(info["final_obs"][~done], obs[~done])
    assert ended > 0
    codes = info["termination"]
    assert set(np.unique(codes)) <= {0, 1, 2, 3}


def test_vector_env_max_episode_steps_and_given_targets():
    env = make_vec(8, stage=1, max_episode_steps=50)
    targets = np.array([[250.0, 450.0]] * 8)
    env.reset(seed=0, options={"targets": targets})
    assert np.all(env.unwrapped.xt == 250.0)
    for _step in range(50):
        _, _, terminated, truncated, info = env.step(np.zeros(8, dtype=np.int64))
    assert truncated.all() and not terminated.any()
    assert np.all(info["termination"] == dynamics.OUTCOME_TRUNCATED)
    assert np.all(info["steps"] == 50)


def _noisy_ensemble():
    from lcn_core.sim.motion import MotionEnsemble, normal_model

    def robot(turn: float) -> object:
        side = {"advance": (0.0, 0.0), "post_turn_deg": (0.0, 0.0)}
        return normal_model(
            {
                "left": {"pre_turn_deg": (-turn, 10.0), **side},
                "middle": {"pre_turn_deg": (0.0, 3.0), "advance": (18.0, 4.0), "post_turn_deg": (-25.0, 5.0)},
                "right": {"pre_turn_deg": (turn, 10.0), **side},
            }
        )

    return MotionEnsemble(robot(30.0), (robot(20.0), robot(45.0)))


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", [{"stage": 4}, {"stage": 1}, {"stage": 4, "model": "ensemble"}])
def test_vector_env_parallel_halves_match_serial(kwargs):
    """The two threads (each drawing its own columns of the step's uniforms, each resetting its
    half of the ended envs) give the one thread's episodes bit for bit, info included."""
    if kwargs.get("model") == "ensemble":
        kwargs = {**kwargs, "model": _noisy_ensemble()}
    n = 20_001  # halves of unequal size
    big = make_vec(n, parallel=True, **kwargs)
    small = make_vec(n, parallel=False, **kwargs)
    rng = np.random.default_rng(0)
    a, _ = big.reset(seed=3)
    b, _ = small.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    ended = 0
    for _ in range(30):
        actions = rng.integers(0, 3, n)
        a, ra, ta, tra, ia = big.step(actions)
        b, rb, tb, trb, ib = small.step(actions)
        for got, expected in ((a, b), (ra, rb), (ta, tb), (tra, trb)):
            np.testing.assert_array_equal(got, expected)
        for key in ("final_obs", "_final_obs", "termination", "is_success", "steps"):
            np.testing.assert_array_equal(ia[key], ib[key])
        ended += int(ia["_final_obs"].sum())
    assert ended > n  # resets on both threads were exercised
    big.close(), small.close()


def test_a_uniform_block_drawn_in_slices_is_the_sequential_draw():
    from numpy.random import PCG64, Generator

    from lcn_core.sim.uniform_block import UniformBlock

    sequential, sliced = Generator(PCG64(11)), Generator(PCG64(11))
    for generator in (sequential, sliced):
        generator.integers(3, size=1)  # leaves a buffered 32-bit half, which advance() would clear
    expected = sequential.random((3, 1001))
    block = UniformBlock(sliced, 3, 1001)
    got = np.empty((3, 1001))
    for lo, hi in ((600, 1001), (0, 1), (1, 600)):  # any order, any split
        block.fill(got, lo, hi)
    np.testing.assert_array_equal(got, expected)
    # the generator is left where the sequential draw leaves it, buffered half included
    np.testing.assert_array_equal(sliced.integers(3, size=9), sequential.integers(3, size=9))
    np.testing.assert_array_equal(sliced.random(5), sequential.random(5))
    with pytest.raises(TypeError, match="PCG64"):
        UniformBlock(Generator(np.random.MT19937(0)), 3, 10)


# -- seeding -------------------------------------------------------------------------------------
@pytest.mark.parametrize("stage", STAGES)
def test_seeding_reproduces_episodes(stage):
    def rollout(seed):
        env = gym.make("LCNSwimmer-v0", stage=stage)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        rng = np.random.default_rng(0)
        for _ in range(300):
            obs, reward, terminated, truncated, _ = env.step(int(rng.integers(0, 3)))
            trace.append(np.append(obs, reward))
            if terminated or truncated:
                trace.append(env.reset()[0])
        return np.concatenate(trace)

    np.testing.assert_array_equal(rollout(7), rollout(7))
    if stage > 1:
        assert not np.array_equal(rollout(7), rollout(8))


def test_vector_seeding_reproduces():
    def rollout(seed):
        env = make_vec(100, stage=4)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(1)
        for _ in range(50):
            out.append(env.step(rng.integers(0, 3, 100))[0])
        return np.stack(out)

    np.testing.assert_array_equal(rollout(1), rollout(1))
    assert not np.array_equal(rollout(1), rollout(2))


# -- bad input -----------------------------------------------------------------------------------
@pytest.mark.parametrize("action", [3, -1, 1.5, "1", None, True])
def test_bad_action_names_the_allowed_values(action):
    env = SwimmerEnv()
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action: must be one of 0 \(clockwise"):
        env.step(action)


def test_bad_vector_actions():
    env = make_vec(4)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="actions: must be one of 0"):
        env.step(np.array([0, 1, 2, 3]))
    with pytest.raises(ConfigError, match=r"actions: must have shape \(4,\)"):
        env.step(np.array([0, 1]))
    with pytest.raises(ConfigError, match="actions"):
        env.step(np.array([0.5, 1, 1, 1]))


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"target": (10, 10)}, r"target: must lie inside the boundary circle"),
        ({"target": (600, 250)}, r"target: must lie inside the boundary circle"),
        ({"target": (float("nan"), 250)}, r"target\[0\]: must be a finite number"),
        ({"target": (250, float("inf"))}, r"target\[1\]: must be a finite number"),
        ({"target": (155, 210)}, r"target: must be more than 50 from the start"),
        ({"target": "sometimes"}, r"target: must be an \(x, y\) pair.*'fixed', 'six', 'random'"),
        ({"reward": "generous"}, r"reward: must be one of 'thesis-code', 'thesis-text', 'potential'"),
        ({"stage": 5}, r"stage: must be one of 1, 2, 3, 4"),
        ({"stage": True}, r"stage: must be one of 1, 2, 3, 4"),
        ({"reset_mode": "fast"}, r"reset_mode: must be one of 'thesis', 'clean'"),
        ({"forward_noise": "during"}, r"forward_noise: must be one of 'after', 'before'"),
        ({"target": TargetCycle(every=0)}, r"target.every: must be a whole number in \[1, inf\]"),
        ({"target": RandomTargets(margin=-1)}, r"target.margin: must be in \[0, 250\)"),
        ({"render_mode": "depth"}, r"render_mode: must be None or 'rgb_array'"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode:UserWarning")
def test_bad_configuration_names_the_argument(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        gym.make("LCNSwimmer-v0", **kwargs)
    with pytest.raises(ConfigError, match=pattern):
        make_vec(2, **kwargs)


def test_bad_reset_target_options():
    env = SwimmerEnv()
    with pytest.raises(ConfigError, match=r"options\['target'\]: must lie inside"):
        env.reset(seed=0, options={"target": (0, 0)})
    venv = make_vec(3)
    with pytest.raises(ConfigError, match=r"options\['targets'\]\[1\]: must lie inside"):
        venv.reset(seed=0, options={"targets": [[250, 450], [0, 0], [250, 450]]})
    with pytest.raises(ConfigError, match=r"options\['targets'\]: must have shape \(3, 2\)"):
        venv.reset(seed=0, options={"targets": [[250, 450]] * 2})
    with pytest.raises(ConfigError, match="num_envs: must be a whole number"):
        make_vec(0)


def test_step_after_end_requires_reset():
    env = SwimmerEnv(reset_mode="clean")
    env.reset(seed=0)
    for _ in range(6):
        env.step(0)
    while True:
        *_, terminated, _, _ = env.step(1)
        if terminated:
            break
    with pytest.raises(RuntimeError, match="reset"):
        env.step(1)


# -- rendering -----------------------------------------------------------------------------------
def test_render_draws_circle_body_target_and_trajectory():
    env = SwimmerEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for action in (1, 1, 2, 1, 1):
        env.step(action)
    frame = env.render()
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    body = (np.abs(frame[..., 0].astype(int) - 77) < 10) & (np.abs(frame[..., 2].astype(int) - 238) < 10)
    grey = (frame[..., 0] == 140) & (frame[..., 1] == 140)
    assert red.sum() > 1000 and body.sum() > 100 and grey.sum() > 20
    # the target dot sits at (150, 400) -> pixel row 100, column 150
    assert red[100, 150]
    assert SwimmerEnv().render() is None


def test_action_numbering_matches_the_thesis_k():
    from lcn_core.sim import LEG_NAMES, Action, from_thesis_k, thesis_k

    assert [thesis_k(a) for a in Action] == [1, 2, 3]
    assert [from_thesis_k(k) for k in (1, 2, 3)] == [Action.CLOCKWISE, Action.FORWARD, Action.ANTICLOCKWISE]
    assert [LEG_NAMES[a] for a in Action] == ["left", "middle", "right"]
    with pytest.raises(ValueError, match="k must be 1"):
        from_thesis_k(4)
