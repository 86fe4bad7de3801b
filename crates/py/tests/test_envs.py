"""The gymnasium envs: env_checker, spaces, seeds, bad input."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import scoutflow

IDS = ["scoutflow/Search-v0", "scoutflow/Transit-v0", "scoutflow/Global-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    bad = [str(w.message) for w in caught if "observation" in str(w.message).lower()]
    assert not bad, bad


@pytest.mark.parametrize(
    "cls,kw",
    [
        (scoutflow.SearchEnv, {"model": "iris", "room_gen": "one-obstacle", "random_size": True,
                               "random_shapes": True, "noisy": True, "view_radius": 0.5}),
        (scoutflow.SearchEnv, {"model": "approximate", "room_gen": "empty", "max_steps": 10}),
        (scoutflow.TransitEnv, {"model": "basic", "noisy": True}),
        (scoutflow.GlobalEnv, {"cost": "distance", "permute": False}),
    ],
)
def test_check_env_with_options(cls, kw):
    check_env(cls(**kw), skip_render_check=True)


def test_spaces_and_shapes():
    s = scoutflow.SearchEnv()
    assert s.observation_space.shape == (47,) and s.action_space.shape == (3,)
    assert s.observation_space.high[0] == 6.0
    assert s.observation_space.high[40] == np.float32(14.142136)
    t = scoutflow.TransitEnv()
    assert t.observation_space.shape == (48,)
    assert t.observation_space.high[0] == 2.5 and t.observation_space.high[44] == np.float32(np.pi)
    g = scoutflow.GlobalEnv()
    assert g.observation_space.shape == (11,) and g.action_space.n == 4
    obs, _ = g.reset(seed=3)
    assert obs.dtype == np.float32 and obs[6] in (0, 1, 2, 3)
    assert g.action_masks().tolist() == [True] * 4


def test_seeds_reproduce_episodes():
    def run(seed):
        env = scoutflow.SearchEnv(model="iris", noisy=True, random_size=True, random_shapes=True)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(100):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            out.append(np.append(obs, r))
            if term or trunc:
                break
        return np.concatenate(out)

    assert np.array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_action_is_scaled_by_a_quarter():
    env = scoutflow.SearchEnv(model="basic", room_gen="empty")
    env.reset(seed=1)
    obs, *_ = env.step(np.array([1.0, -0.4, 0.0], np.float32))
    # The basic model reaches the setpoint in one step: velocities 0.25 and -0.1.
    assert obs[44] == pytest.approx(0.25, abs=1e-6)
    assert obs[45] == pytest.approx(-0.1, abs=1e-6)


def test_global_rewards_and_solver():
    env = scoutflow.GlobalEnv()
    obs, _ = env.reset(seed=0)
    loc = int(obs[6])
    assert max(env.q_values()) == pytest.approx(3.7)
    _, r, term, trunc, info = env.step(loc)
    assert r == 1.0 and not term and info["is_success"] is False
    _, r, *_ = env.step(np.int64(loc))
    assert r == -1.0


def test_global_one_hot_location_passes_the_checker_and_lays_out_its_sidecar():
    env = scoutflow.GlobalEnv(location="one-hot", exploring_starts=True)
    assert env.observation_space.shape == (14,)
    assert env.observation_space.high.max() == 1.0
    check_env(env, skip_render_check=True)
    index = scoutflow.GlobalEnv()
    for seed in range(5):
        a, _ = env.reset(seed=seed)
        b, _ = index.reset(seed=seed)
        assert list(a[:6]) == list(b[:6])
        assert a[6:10].sum() == 1.0
    from scoutflow import sidecar

    blocks = sidecar.observation_layout("global", 14, "one-hot")
    assert [(b["name"], b["count"]) for b in blocks] == [
        ("adjacency", 6),
        ("location", 4),
        ("searched", 4),
    ]
    with pytest.raises(ValueError, match="location"):
        scoutflow.GlobalEnv(location="binary")


def test_bad_input_raises():
    with pytest.raises(ValueError, match="unknown model"):
        scoutflow.SearchEnv(model="gazebo")
    with pytest.raises(ValueError, match="room_gen"):
        scoutflow.SearchEnv(room_gen="two-obstacles")
    with pytest.raises(TypeError, match="unknown option"):
        scoutflow.SearchEnv(colour="red")
    with pytest.raises(TypeError, match="must be a bool"):
        scoutflow.SearchEnv(noisy="yes")
    with pytest.raises(ValueError, match="view_radius"):
        scoutflow.SearchEnv(view_radius=-1.0)
    with pytest.raises(ValueError, match="max_steps"):
        scoutflow.SearchEnv(max_steps=0)
    with pytest.raises(ValueError, match="cost"):
        scoutflow.GlobalEnv(cost="cheap")
    with pytest.raises(ValueError, match="no-such.yaml"):
        scoutflow.TransitEnv(map_path="no-such.yaml")
    env = scoutflow.SearchEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    g = scoutflow.GlobalEnv()
    g.reset(seed=0)
    with pytest.raises(ValueError):
        g.step(7)
    with pytest.raises(ValueError):
        g.step(1.5)
    native = scoutflow._native.Env("search")
    native.reset(0)
    with pytest.raises(TypeError):
        native.step(np.zeros(3, np.float64))
    with pytest.raises(ValueError, match="shape"):
        native.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="contiguous"):
        native.step(np.zeros(6, np.float32)[::2])
    with pytest.raises(ValueError, match="kind"):
        scoutflow._native.Env("swim")


def test_render_chart(tmp_path):
    path = tmp_path / "curve.png"
    scoutflow.render_chart(str(path), "Learning", "steps", "return",
                           [("ppo", [0, 1, 2], [0.0, 5.0, 7.5]), ("trpo", [0, 2], [1.0, 2.0])])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="2 x values and 3 y values"):
        scoutflow.render_chart(str(path), "t", "x", "y", [("a", [0, 1], [1, 2, 3])])
    with pytest.raises(OSError):
        scoutflow.render_chart(str(tmp_path / "no" / "dir.png"), "t", "x", "y", [("a", [0], [1])])
