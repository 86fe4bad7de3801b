"""Gymnasium envs over the native Scoutflow environments.

Continuous envs take actions in ``Box(-1, 1, (3,), float32)`` and multiply them by
``ACTION_SCALE = 0.25`` before the Rust step, which adds them to the velocity setpoint (body x,
body y, yaw rate) and clamps it to the limits (SPEC.md). Observations are the raw SPEC.md
vectors; ``observation_space`` has the SPEC.md ranges. The iris model's velocities can overshoot
0.5 m/s a little: observations are not clipped (the policy runtime sees them raw too).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native

ACTION_SCALE = 0.25
"""Actions in [-1, 1] are multiplied by this before the Rust step (which takes [-0.25, 0.25])."""

DIAGONAL_M = float(np.float32(10.0 * np.sqrt(2.0)))  # 14.142136


def local_observation_space(kind: str) -> spaces.Box:
    """The SPEC.md ranges: hazards, sectors, (bearing,) velocities."""
    hazard_max = 6.0 if kind == "search" else 2.5
    low = [0.0] * 36 + [0.0] * 8
    high = [hazard_max] * 36 + [DIAGONAL_M] * 8
    if kind == "transit":
        low += [-np.pi]
        high += [np.pi]
    low += [-0.5, -0.5, -0.5]
    high += [0.5, 0.5, 0.5]
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def _check_seed(seed: Any) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
    return int(seed)


class _LocalEnv(gym.Env):
    metadata = {"render_modes": []}
    _kind = ""

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (only None)")
        self.options = dict(options)
        self._env = _native.Env(self._kind, **options)
        self.observation_space = local_observation_space(self._kind)
        self.action_space = spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        self.render_mode = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = _check_seed(seed)
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        obs = self._env.reset(seed)
        return obs, {}

    def step(self, action):
        a = np.ascontiguousarray(action, dtype=np.float32)
        if a.shape != (3,):
            raise ValueError(f"action has shape {a.shape}, expected (3,)")
        # The native step multiplies by ACTION_SCALE in float32 (as `a * np.float32(0.25)`
        # would) and returns (obs, float, bool, bool, dict).
        return self._env.step(a, ACTION_SCALE)


class SearchEnv(_LocalEnv):
    """Search one generated room (observation 47). Options: ``model`` (basic|approximate|iris,
    default basic), ``room_gen`` (general|empty|one-obstacle), ``random_size``,
    ``random_shapes``, ``noisy``, ``view_radius`` (1.0), ``max_steps`` (1800)."""

    _kind = "search"


class TransitEnv(_LocalEnv):
    """Follow a transit sub-map to another room (observation 48). Options: ``model``,
    ``noisy``, ``view_radius``, ``max_steps``, ``map_path`` (default maps/case2-transit.yaml)."""

    _kind = "transit"


class GlobalEnv(gym.Env):
    """The paper's global MDP: Discrete(n) rooms, observation adjacency bits (upper triangle),
    location, searched flags. Options: ``cost`` (paper|distance), ``distance_weight``,
    ``max_steps`` (20), ``permute`` (relabel the four-room graphs, default True),
    ``exploring_starts`` (draw the searched set at reset too, so training visits every state;
    default False), ``location`` (``"index"``: the room index as one value, the paper's form
    and the default; ``"one-hot"``: n flags), ``map_path`` (the N-room form of a map; use
    ``action_masks()``)."""

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (only None)")
        self.options = dict(options)
        self._env = _native.Env("global", **options)
        n = self._env.n_actions
        tri = n * (n - 1) // 2
        size = self._env.obs_len
        low = np.zeros(size, np.float32)
        high = np.ones(size, np.float32)
        if size == tri + 1 + n:
            high[tri] = n - 1  # the room index
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(n)
        self.render_mode = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = _check_seed(seed)
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        return self._env.reset(seed), {}

    def step(self, action):
        a = np.asarray(action)
        if a.shape not in ((), (1,)) or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"action must be one int room index, got {action!r}")
        obs, reward, terminated, truncated, info = self._env.step(
            np.array([int(a.reshape(-1)[0])], np.float32)
        )
        return obs, float(reward), bool(terminated), bool(truncated), info

    def action_masks(self) -> np.ndarray:
        """Useful actions now (unsearched reachable rooms), for sb3-contrib's MaskablePPO."""
        return self._env.action_mask()

    def q_values(self) -> list[float]:
        """The optimal return of each action now (exact dynamic programming)."""
        return self._env.q_values()
