"""Scoutflow's learning environments as Gymnasium envs, backed by the Rust crate scoutflow-env.

- ``SearchEnv``, ``TransitEnv``, ``GlobalEnv``: ``gymnasium.Env`` classes, registered as
  ``scoutflow/Search-v0``, ``scoutflow/Transit-v0`` and ``scoutflow/Global-v0``.
- ``make_vec_env(kind, num_envs, seed, **kw)``: a Stable-Baselines3 ``VecEnv`` over the native
  batched step (SB3 is imported only here, lazily).
- ``render_chart(path, title, x_label, y_label, series)``: a line-chart PNG by the Rust renderer.
"""

from . import _native
from ._native import render_chart
from .envs import ACTION_SCALE, GlobalEnv, SearchEnv, TransitEnv
from .vec import make_vec_env

__all__ = [
    "ACTION_SCALE",
    "GlobalEnv",
    "SearchEnv",
    "TransitEnv",
    "make_vec_env",
    "render_chart",
]


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    for env_id, entry in [
        ("scoutflow/Search-v0", "scoutflow.envs:SearchEnv"),
        ("scoutflow/Transit-v0", "scoutflow.envs:TransitEnv"),
        ("scoutflow/Global-v0", "scoutflow.envs:GlobalEnv"),
    ]:
        if env_id not in registry:
            register(id=env_id, entry_point=entry)


_register()
