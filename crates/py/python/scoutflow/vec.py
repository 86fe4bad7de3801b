"""A vectorised env over the native batch, in Stable-Baselines3's ``VecEnv`` API.

``make_vec_env`` returns a subclass of ``stable_baselines3.common.vec_env.VecEnv`` when SB3 is
installed (imported lazily, here only); without SB3 it returns the same class on a plain base, with
the same methods, so that other learners can use it too. Finished copies reset at once: the
observation returned for them is the first of the new episode and the last one is in
``infos[i]["terminal_observation"]`` (``"TimeLimit.truncated"`` tells a truncation), as SB3 does.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces

from . import _native
from .envs import ACTION_SCALE, GlobalEnv, local_observation_space

KINDS = ("search", "transit", "global")


class _BatchMixin:
    """The SB3 ``VecEnv`` methods over a ``scoutflow._native.VecEnv``."""

    def _setup(self, kind: str, num_envs: int, seed: int | None, options: dict) -> None:
        self.kind = kind
        self.options = dict(options)
        self._native = _native.VecEnv(kind, num_envs, **options)
        n, ol = self._native.num_envs, self._native.obs_len
        self._obs = np.zeros((n, ol), np.float32)
        self._rewards = np.zeros(n, np.float32)
        self._terminated = np.zeros(n, np.bool_)
        self._truncated = np.zeros(n, np.bool_)
        self._actions = np.zeros((n, self._native.action_len), np.float32)
        self._first_seed = seed
        self._discrete = kind == "global"

    @staticmethod
    def spaces_for(kind: str, options: dict):
        if kind == "global":
            probe = GlobalEnv(**options)
            return probe.observation_space, probe.action_space
        return local_observation_space(kind), spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)

    # --- SB3 VecEnv API -------------------------------------------------------------------
    def reset(self):
        seeds = getattr(self, "_seeds", None) or []
        seed = seeds[0] if seeds and seeds[0] is not None else self._first_seed
        self._first_seed = None
        self._native.reset_into(self._obs, None if seed is None else int(seed))
        if hasattr(self, "_reset_seeds"):
            self._reset_seeds()
        if hasattr(self, "_reset_options"):
            self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._obs.copy()

    def step_async(self, actions) -> None:
        a = np.asarray(actions)
        n = self.num_envs
        if self._discrete:
            if a.shape not in ((n,), (n, 1)) or not np.issubdtype(a.dtype, np.integer):
                raise ValueError(f"actions must be {n} int room indices, got shape {a.shape}")
            self._actions[:, 0] = a.reshape(n)
        else:
            if a.shape != (n, 3):
                raise ValueError(f"actions have shape {a.shape}, expected ({n}, 3)")
            np.multiply(a, ACTION_SCALE, out=self._actions, casting="unsafe")

    def step_wait(self):
        self._native.step_into(
            self._actions, self._obs, self._rewards, self._terminated, self._truncated
        )
        infos = self._native.infos()
        dones = self._terminated | self._truncated
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = self._native.final_obs(int(i))
            infos[i]["TimeLimit.truncated"] = bool(self._truncated[i] and not self._terminated[i])
        return self._obs.copy(), self._rewards.copy(), dones, infos

    def step(self, actions):
        self.step_async(actions)
        return self.step_wait()

    def close(self) -> None:
        pass

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        values = {
            "render_mode": None,
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "options": self.options,
        }
        if attr_name not in values:
            raise AttributeError(f"scoutflow vec env copies have no attribute {attr_name!r}")
        return [values[attr_name] for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"scoutflow vec env copies do not allow setting {attr_name!r}")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        if method_name == "action_masks":
            masks = self.action_masks()
            return [masks[i] for i in self._indices(indices)]
        raise AttributeError(f"scoutflow vec env copies have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def action_masks(self) -> np.ndarray:
        """Masks ``[num_envs, n_rooms]`` of the global env."""
        return self._native.action_masks()

    def final_obs(self, i: int):
        """The last observation of copy ``i``'s episode that ended in the latest step."""
        return self._native.final_obs(i)


class _PlainVecEnv:
    """Stand-in base when Stable-Baselines3 is not installed."""

    def __init__(self, num_envs: int, observation_space, action_space) -> None:
        self.num_envs = num_envs
        self.observation_space = observation_space
        self.action_space = action_space
        self.render_mode = None
        self.reset_infos = [{} for _ in range(num_envs)]
        self._seeds = [None for _ in range(num_envs)]

    def seed(self, seed: int | None = None):
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return self._seeds

    def _reset_seeds(self) -> None:
        self._seeds = [None for _ in range(self.num_envs)]


_CLASS = None


def _vec_class():
    global _CLASS
    if _CLASS is None:
        try:
            from stable_baselines3.common.vec_env import VecEnv  # lazy: SB3 is optional
        except ImportError:
            VecEnv = _PlainVecEnv
        _CLASS = type("ScoutflowVecEnv", (_BatchMixin, VecEnv), {"__module__": __name__})
    return _CLASS


def make_vec_env(
    kind: str, num_envs: int, seed: int | None = 0, *, threads: int = 1, **options: Any
):
    """``num_envs`` copies of env ``kind`` (search, transit, global) with ``options`` (the
    envs' keyword options), copy i seeded ``seed + i`` at the first reset. ``threads``: OS
    threads a step runs the copies on (the Rust side; the result does not depend on it)."""
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ValueError(f"threads must be a positive int, got {threads!r}")
    if kind not in KINDS:
        raise ValueError(f"unknown env kind {kind!r}; choose search, transit or global")
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
    if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
    cls = _vec_class()
    obs_space, act_space = _BatchMixin.spaces_for(kind, options)
    env = cls.__new__(cls)
    env._setup(kind, int(num_envs), seed, options)
    env._native.threads = int(threads)
    cls.__bases__[1].__init__(env, int(num_envs), obs_space, act_space)
    return env
