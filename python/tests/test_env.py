"""posefree.VectorEnv: Gymnasium 1.x vector semantics over the C++ environment, observations that
are the environment's own buffer, the teacher's action scores, errors and object lifetimes."""

import gc

import numpy as np
import pytest

import posefree


@pytest.fixture(scope="module")
def env(toy_dataset):
    return posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=8, seed=3, width=64, height=48,
                              max_steps=4, action_scores="joint")


def test_shapes_dtypes_and_spaces(env):
    obs, info = env.reset(seed=0)
    assert obs.shape == (8, 48, 64, 8) and obs.dtype == np.uint8
    assert env.single_observation_space.shape == (48, 64, 8) and env.observation_space.shape == (8, 48, 64, 8)
    assert env.single_action_space.nvec.tolist() == [13, 13] and env.action_space.shape == (8, 2)
    assert env.observation_space.contains(obs)
    actions = env.action_space.sample(np.random.default_rng(0))
    assert env.action_space.contains(actions)
    obs, reward, terminated, truncated, info = env.step(actions)
    assert reward.shape == (8,) and reward.dtype == np.float32
    assert terminated.dtype == bool and truncated.dtype == bool
    for key in ("iou", "iou_before", "reward_iou", "reward_centre", "reward_goal", "steps", "reset", "obj_id",
                "action_scores", "action_scores_valid"):
        assert len(info[key]) == 8, key
    assert info["action_scores"].shape == (8, 169)
    assert np.all(info["steps"] == 1) and not info["reset"].any()
    assert env.metadata["autoreset_mode"] == "NextStep"


def test_observations_are_the_environments_buffer(env):
    obs, _ = env.reset(seed=1)
    pointer = obs.__array_interface__["data"][0]
    assert not obs.flags.owndata
    before = obs.copy()
    obs2, *_ = env.step(np.zeros((8, 2), np.int64) + [1, 0])  # a rotation op for every episode
    assert obs2 is obs and obs2.__array_interface__["data"][0] == pointer
    assert not np.array_equal(before, obs)  # rewritten in place by the step
    torch = pytest.importorskip("torch")
    tensor = env.observations_torch()
    assert tensor.dtype == torch.uint8 and tensor.data_ptr() == pointer


def test_action_scores_every_kth_state(toy_dataset):
    sparse = posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=8, seed=3, width=64, height=48,
                                max_steps=4, action_scores="single", action_scores_every=2)
    _, info = sparse.reset(seed=0)
    ended = np.zeros(8, bool)
    for _ in range(3):  # slot i is scored at its steps n with (n + i) even, unless its episode ended
        expected = ((info["steps"] + np.arange(8)) % 2 == 0) & ~ended
        np.testing.assert_array_equal(info["action_scores_valid"], expected)
        assert not info["action_scores"][~expected].any()
        _, _, terminated, truncated, info = sparse.step(np.zeros((8, 2), np.int64))
        ended = terminated | truncated


def test_action_scores_are_the_rewards_the_actions_get(env):
    rng = np.random.default_rng(5)
    env.reset(seed=2)
    for _ in range(3):
        _, _, _, _, before = env.step(rng.integers(0, 13, (8, 2)))
        actions = rng.integers(0, 13, (8, 2))
        _, reward, _, _, info = env.step(actions)
        stepped = before["action_scores_valid"] & ~info["reset"]
        expected = before["action_scores"][np.arange(8), 13 * actions[:, 0] + actions[:, 1]]
        np.testing.assert_array_equal(reward[stepped], expected[stepped])


def test_next_step_autoreset(env):
    env.reset(seed=4)
    noop = np.zeros((8, 2), np.int64)
    for step in range(1, 5):
        _, reward, terminated, truncated, info = env.step(noop)
        done = terminated | truncated
        if step < 4:
            assert not truncated.any()
    assert truncated[~terminated].all()  # max_steps = 4
    _, reward, terminated, truncated, info = env.step(noop)
    assert info["reset"][done].all() and np.all(reward[done] == 0) and not (terminated | truncated)[done].any()


def test_same_seed_same_episodes(toy_dataset):
    runs = []
    for _ in range(2):
        e = posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=4, seed=9, width=64, height=48)
        obs, _ = e.reset(seed=7)
        rewards = [e.step(np.full((4, 2), [3, 5]))[1].copy() for _ in range(3)]
        runs.append((obs.copy(), np.array(rewards), e.poses()[1].copy()))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_continuous_actions(toy_dataset):
    e = posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=4, seed=1, width=64, height=48,
                           actions="continuous")
    e.reset(seed=0)
    assert e.action_space.shape == (4, 7)
    a = np.zeros((4, 7), np.float32)
    a[:, 0] = 1  # identity quaternion
    a[:, 4] = 2.0  # 2 px to the right
    t0 = e.poses()[1].copy()
    e.step(a)
    assert np.all(e.poses()[1][:, 0] > t0[:, 0])
    a[0, 5] = np.nan
    with pytest.raises(ValueError, match="episode 0"):
        e.step(a)


def test_reward_and_noise_settings(toy_dataset):
    def make(**settings):
        return posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=4, seed=2, width=64, height=48,
                                  **settings)

    # No initial noise: every episode starts at its ground truth, whose render is the target.
    _, info = make(rotation_noise_deg=0.0, translation_noise_mm=[0, 0, 0]).reset(seed=0)
    assert np.all(info["iou"] > 0.999), info["iou"]
    # r_C as a difference: a no-op step changes no centroid, so it earns no centring reward;
    # without sigma_c the reward is the IoU term alone (no episode reaches the goal from the noise).
    e = make(centre_difference=True, sigma_c=0.0)
    e.reset(seed=0)
    _, reward, terminated, _, info = e.step(np.zeros((4, 2), np.int64))
    assert np.all(info["reward_centre"] == 0)
    e.step(np.full((4, 2), [4, 9]))
    _, reward, terminated, _, info = e.step(np.full((4, 2), [4, 9]))
    assert not terminated.any() and np.any(info["reward_centre"] != 0)
    np.testing.assert_allclose(reward, info["reward_iou"], rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match="sds must be non-negative"):
        make(rotation_noise_deg=-1.0).reset()
    with pytest.raises(ValueError, match="min_scale"):
        make(noise_min_scale=0.0)


def test_box_coverage_gives_the_box_channel_sub_pixel_edges(toy_dataset):
    def box_channel(**settings):
        obs, _ = posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=4, seed=2, width=64,
                                    height=48, **settings).reset(seed=0)
        return obs[..., 3].astype(np.int32)

    point, covered = box_channel(), box_channel(box_coverage=True)
    assert set(np.unique(point)) <= {0, 255}  # the paper's fill
    assert ((covered > 0) & (covered < 255)).sum() > 20  # the edges' covered fractions
    # A pixel all inside the box has its centre inside; one all outside, outside.
    assert np.all(point[covered == 255] == 255) and np.all(point[covered == 0] == 0)


def test_bad_input(env, toy_dataset, tmp_path):
    env.reset()
    with pytest.raises(ValueError, match=r"discrete actions must have shape \[8, 2\]"):
        env.step(np.zeros((7, 2), np.int64))
    with pytest.raises(ValueError, match=r"actions\[2\] = \(13, 0\)"):
        env.step(np.array([[0, 0]] * 2 + [[13, 0]] + [[0, 0]] * 5))
    with pytest.raises(ValueError, match="must be integers"):
        env.step(np.zeros((8, 2), np.float32))
    with pytest.raises(TypeError, match="unknown setting 'colour'"):
        posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=2, colour=1)
    with pytest.raises(ValueError, match="no annotation of objects 77"):
        posefree.VectorEnv(posefree.Dataset(str(toy_dataset), split="train"), [77], num_envs=2)
    with pytest.raises(RuntimeError):
        posefree.VectorEnv(str(tmp_path / "missing"), None, num_envs=2)
    with pytest.raises(ValueError, match="num_envs"):
        posefree.VectorEnv(str(toy_dataset), None, split="train", num_envs=0)


def test_lifetimes_in_any_order(toy_dataset):
    device = posefree.Device()
    data = posefree.Dataset(str(toy_dataset), split="train")
    e = posefree.VectorEnv(data, None, num_envs=2, seed=0, width=64, height=48, device=device)
    obs, _ = e.reset(seed=0)
    del device, data
    gc.collect()
    e.step(np.zeros((2, 2), np.int64))
    del e
    gc.collect()
    assert obs.shape == (2, 48, 64, 8) and obs.sum() >= 0  # the view keeps the environment and its device alive
    del obs
    gc.collect()
