"""The vectorised env: shapes, auto-reset, seeds, bad input."""

import numpy as np
import pytest

import scoutflow


def test_shapes_and_auto_reset():
    venv = scoutflow.make_vec_env("search", 4, seed=7, max_steps=3)
    obs = venv.reset()
    assert obs.shape == (4, 47) and obs.dtype == np.float32
    for k in range(1, 4):
        obs, rew, dones, infos = venv.step(np.zeros((4, 3), np.float32))
        assert obs.shape == (4, 47) and rew.shape == (4,) and dones.shape == (4,)
        assert dones.tolist() == [k == 3] * 4
    for i in range(4):
        term = infos[i]["terminal_observation"]
        assert term.shape == (47,) and infos[i]["TimeLimit.truncated"] is True
    # The same first episode from a lone env seeded 7 + i, then its next reset.
    for i in range(4):
        env = scoutflow.SearchEnv(max_steps=3)
        env.reset(seed=7 + i)
        for _ in range(3):
            last, *_ = env.step(np.zeros(3, np.float32))
        assert np.array_equal(infos[i]["terminal_observation"], last)
        fresh, _ = env.reset()
        assert np.array_equal(obs[i], fresh)


def test_seeds_reproduce():
    def run(seed):
        venv = scoutflow.make_vec_env("transit", 3, seed=seed, noisy=True)
        out = [venv.reset()]
        for _ in range(20):
            o, r, d, _ = venv.step(np.full((3, 3), 0.5, np.float32))
            out += [o, r[:, None]]
        return np.concatenate(out, axis=1)

    assert np.array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_threads_change_nothing_but_the_speed():
    def run(threads):
        venv = scoutflow.make_vec_env("search", 5, seed=3, threads=threads, model="iris", max_steps=30)
        out = [venv.reset()]
        for k in range(60):
            a = np.full((5, 3), 0.3 if k % 7 else -0.6, np.float32)
            o, r, d, _ = venv.step(a)
            out += [o, r[:, None], d[:, None].astype(np.float32)]
        assert venv._native.threads == min(threads, 5)
        return np.concatenate(out, axis=1)

    one = run(1)
    assert np.array_equal(one, run(2))
    assert np.array_equal(one, run(8))
    with pytest.raises(ValueError, match="threads"):
        scoutflow.make_vec_env("search", 2, threads=0)


def test_global_vec_env_and_masks():
    venv = scoutflow.make_vec_env("global", 5, seed=0)
    obs = venv.reset()
    assert obs.shape == (5, 11)
    masks = venv.env_method("action_masks")
    assert len(masks) == 5 and all(m.shape == (4,) for m in masks)
    loc = obs[:, 6].astype(np.int64)
    _, rew, dones, _ = venv.step(loc)
    assert rew.tolist() == [1.0] * 5 and not dones.any()


def test_bad_input_raises():
    with pytest.raises(ValueError, match="kind"):
        scoutflow.make_vec_env("fly", 2)
    with pytest.raises(ValueError, match="num_envs"):
        scoutflow.make_vec_env("search", 0)
    with pytest.raises(TypeError, match="unknown option"):
        scoutflow.make_vec_env("search", 2, speed=3)
    venv = scoutflow.make_vec_env("search", 2)
    venv.reset()
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 3), np.float32))
    native = scoutflow._native.VecEnv("search", 2)
    obs = np.zeros((2, 47), np.float32)
    native.reset_into(obs, 0)
    args = [np.zeros((2, 3), np.float32), obs, np.zeros(2, np.float32),
            np.zeros(2, np.bool_), np.zeros(2, np.bool_)]
    native.step_into(*args)
    bad = list(args)
    bad[1] = np.zeros((2, 46), np.float32)
    with pytest.raises(ValueError, match=r"obs has shape \[2, 46\], expected \[2, 47\]"):
        native.step_into(*bad)
    bad = list(args)
    bad[2] = np.zeros(2, np.float64)
    with pytest.raises(TypeError):
        native.step_into(*bad)
    bad = list(args)
    bad[3] = np.zeros(3, np.bool_)
    with pytest.raises(ValueError, match="terminated"):
        native.step_into(*bad)
