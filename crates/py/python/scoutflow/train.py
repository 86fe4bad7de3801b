"""Train one Scoutflow policy from its config: ``python -m scoutflow.train CONFIG.toml``.

One command per shipped policy (``policies/configs/NAME.toml``) reproduces it from its config and
seed: it builds the vectorised env (``scoutflow.make_vec_env``), trains with sb3-contrib TRPO (the
paper's algorithm), SB3 PPO or sb3-contrib MaskablePPO on CPU torch with one thread, prints one
progress line per iteration, then writes into ``--out-dir`` (default ``policies``):

- ``NAME.onnx``: the deterministic actor (see ``scoutflow.export``), checked against torch with
  onnxruntime (fails above 1e-5);
- ``NAME.json``: the sidecar (see ``scoutflow.sidecar``), with the training block;
- ``training/NAME-curve.csv`` and ``training/NAME-curve.png``: episode return against steps.

``--smoke`` trains a few thousand steps on short episodes into a temporary folder (for CI). A
config with ``smoke = true`` at its top (``policies/configs/smoke-*.toml``) is a smoke run by
itself: its own short budget, into a temporary folder unless ``--out-dir`` is given, and its
sidecar says ``"smoke": true``. See docs/training.md ("CI smoke training").
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import tempfile
import time
from collections import deque
from typing import Any, Dict, List, Optional

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.9/3.10
    import tomli as tomllib

#: Local kinds have a Box [-1, 1]^3 action; global ones a Discrete room choice.
LOCAL_KINDS = ("search", "transit")

#: What ``--smoke`` trains: this many steps, episodes cut to this many env steps (local kinds).
SMOKE_STEPS = 4000
SMOKE_MAX_STEPS = 200


class ConfigError(ValueError):
    """A config file that cannot be trained from; the message names the file and the key."""


def read_toml(path: str, error: type = ValueError) -> Dict[str, Any]:
    """The TOML file at ``path``; a file that cannot be read or parsed raises ``error`` with a
    message that names it (the RL and the imitation trainers read their configs so)."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise error(f"{path}: cannot read: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML: {e}") from e


def load_config(path: str) -> Dict[str, Any]:
    """Reads and checks a training config (TOML; layout in docs/training.md)."""
    cfg = read_toml(path, ConfigError)
    for key in ("kind", "seed"):
        if key not in cfg:
            raise ConfigError(f"{path}: missing top-level key `{key}`")
    cfg.setdefault("smoke", False)
    if not isinstance(cfg["smoke"], bool):
        raise ConfigError(f"{path}: top-level key `smoke` must be true or false")
    cfg.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    cfg.setdefault("env", {})
    cfg.setdefault("policy", {})
    cfg.setdefault("hyperparameters", {})
    train = cfg.setdefault("train", {})
    for key in ("algorithm", "total_steps", "num_envs", "batch"):
        if key not in train:
            raise ConfigError(f"{path}: missing key `{key}` in [train]")
    if train["batch"] % train["num_envs"] != 0:
        raise ConfigError(
            f"{path}: [train] batch {train['batch']} is not a multiple of num_envs "
            f"{train['num_envs']}"
        )
    if train["algorithm"] not in ALGORITHMS:
        raise ConfigError(
            f"{path}: [train] algorithm {train['algorithm']!r} is not one of {sorted(ALGORITHMS)}"
        )
    return cfg


def _algorithm(name: str):
    if name == "trpo":
        from sb3_contrib import TRPO

        return TRPO
    if name == "ppo":
        from stable_baselines3 import PPO

        return PPO
    from sb3_contrib import MaskablePPO

    return MaskablePPO


ALGORITHMS = ("trpo", "ppo", "maskable_ppo")


def make_env(
    kind: str, num_envs: int, seed: int, env_kwargs: Dict[str, Any], train: Dict, gamma: float
):
    """The vectorised training env, episode-monitored (and normalised if the config says so).

    ``kind`` ``gym:ID`` builds a gymnasium env instead (for testing the pipeline alone).
    """
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    if kind.startswith("gym:"):
        from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

        venv = sb3_make_vec_env(kind[4:], n_envs=num_envs, seed=seed, env_kwargs=env_kwargs)
    else:
        import scoutflow

        venv = scoutflow.make_vec_env(kind, num_envs, seed, **env_kwargs)
    venv = VecMonitor(venv)
    if train.get("normalize_obs", False) or train.get("normalize_reward", False):
        venv = VecNormalize(
            venv,
            norm_obs=bool(train.get("normalize_obs", False)),
            norm_reward=bool(train.get("normalize_reward", False)),
            gamma=gamma,
        )
    if train["algorithm"] == "maskable_ppo":
        venv = _with_masks(venv)
    return venv


def _with_masks(venv):
    """Makes ``has_attr("action_masks")`` true (MaskablePPO asks it; SB3's default asks get_attr)
    and passes ``env_method("action_masks")`` through to the native env."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Masks(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            return self.venv.step_wait()

        def has_attr(self, attr_name: str) -> bool:
            return attr_name == "action_masks" or self.venv.has_attr(attr_name)

    return _Masks(venv)


def policy_kwargs(policy: Dict[str, Any]) -> Dict[str, Any]:
    """SB3 ``policy_kwargs`` from the config's [policy] table."""
    from torch import nn

    activations = {"tanh": nn.Tanh, "relu": nn.ReLU}
    act = policy.get("activation", "tanh")
    if act not in activations:
        raise ConfigError(f"[policy] activation {act!r} is not one of {sorted(activations)}")
    kw: Dict[str, Any] = {
        "net_arch": {
            "pi": list(policy.get("pi", [32, 32])),
            "vf": list(policy.get("vf", [32, 32])),
        },
        "activation_fn": activations[act],
    }
    for key in ("log_std_init", "ortho_init"):
        if key in policy:
            kw[key] = policy[key]
    return kw


def make_progress(total_steps: int, log_every: int):
    """An SB3 callback that prints one line per iteration and keeps the learning-curve rows."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.total = total_steps
            self.log_every = max(1, log_every)
            self.window: deque = deque(maxlen=100)
            self.ep_returns: List[float] = []
            self.ep_lengths: List[float] = []
            self.rows: List[Dict[str, float]] = []
            self.iteration = 0
            self.t0 = time.perf_counter()

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                ep = info.get("episode")
                if ep is not None:
                    self.window.append(float(ep["r"]))
                    self.ep_returns.append(float(ep["r"]))
                    self.ep_lengths.append(float(ep["l"]))
            return True

        def _on_rollout_end(self) -> None:
            self.iteration += 1
            steps = self.num_timesteps
            n = len(self.ep_returns)
            row = {
                "steps": steps,
                "episodes": n,
                "mean_return": sum(self.ep_returns) / n if n else math.nan,
                "rolling_mean_return": _mean(self.window),
                "mean_length": sum(self.ep_lengths) / n if n else math.nan,
            }
            self.rows.append(row)
            self.ep_returns.clear()
            self.ep_lengths.clear()
            elapsed = time.perf_counter() - self.t0
            rate = steps / elapsed if elapsed > 0 else 0.0
            if self.iteration % self.log_every == 0 or steps >= self.total:
                eta = (self.total - steps) / rate if rate > 0 else math.inf
                print(
                    f"iter {self.iteration:5d}  steps {steps:9d}/{self.total}  "
                    f"{rate:8.0f} steps/s  mean return (100 ep) "
                    f"{_fmt(row['rolling_mean_return'])}  episodes {n:4d}  "
                    f"elapsed {_hms(elapsed)}  eta {_hms(eta)}",
                    flush=True,
                )

    return _Progress()


def _mean(xs) -> float:
    return sum(xs) / len(xs) if len(xs) else math.nan


def _fmt(x: float) -> str:
    return "       -" if math.isnan(x) else f"{x:8.1f}"


def _hms(s: float) -> str:
    if not math.isfinite(s):
        return "--:--"
    s = int(round(s))
    return (
        f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"
        if s >= 3600
        else f"{s // 60:d}:{s % 60:02d}"
    )


def write_curve(rows: List[Dict[str, float]], name: str, folder: str) -> List[str]:
    """Writes the learning curve as CSV and, with ``scoutflow.render_chart``, as PNG."""
    os.makedirs(folder, exist_ok=True)
    csv_path = os.path.join(folder, f"{name}-curve.csv")
    keys = ["steps", "episodes", "mean_return", "rolling_mean_return", "mean_length"]
    with open(csv_path, "w", encoding="utf-8") as f:
        f.write(",".join(keys) + "\n")
        for r in rows:
            f.write(",".join("" if _isnan(r[k]) else f"{r[k]:g}" for k in keys) + "\n")
    written = [csv_path]
    try:
        from scoutflow import render_chart
    except ImportError:
        print("note: scoutflow.render_chart is missing: wrote the curve as CSV only", flush=True)
        return written
    series = []
    for key, label in (
        ("mean_return", "episodes of the iteration"),
        ("rolling_mean_return", "last 100 episodes"),
    ):
        pts = [(float(r["steps"]), float(r[key])) for r in rows if not _isnan(r[key])]
        if pts:
            series.append((f"mean return, {label}", [p[0] for p in pts], [p[1] for p in pts]))
    if not series:
        print("note: no episode finished: the curve PNG is not drawn", flush=True)
        return written
    png_path = os.path.join(folder, f"{name}-curve.png")
    render_chart(png_path, f"{name}: learning curve", "environment steps", "episode return", series)
    written.append(png_path)
    return written


def _isnan(x) -> bool:
    return isinstance(x, float) and math.isnan(x)


def _versions() -> Dict[str, str]:
    import importlib.metadata as md

    out = {"python": sys.version.split()[0]}
    for pkg in ("torch", "stable-baselines3", "sb3-contrib", "gymnasium", "onnx", "onnxruntime"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def train_and_export(cfg: Dict[str, Any], args: argparse.Namespace, out_dir: str, command: str):
    """Trains the config's policy and writes ONNX, sidecar and learning curve into ``out_dir``."""
    import numpy as np
    import torch
    from stable_baselines3.common.utils import set_random_seed

    from . import export, sidecar
    from .seeds import check_tuning_seeds

    train = dict(cfg["train"])
    kind = cfg["kind"]
    name = cfg["name"]
    seed = int(cfg["seed"] if args.seed is None else args.seed)
    num_envs_seeded = int(train.get("num_envs", 1))
    # Training takes tuning seeds only: the vectorised env seeds its envs seed, seed + 1, ...
    check_tuning_seeds(f"scoutflow train {name}", seed, max(num_envs_seeded, 1))
    env_kwargs = dict(cfg["env"])
    total = int(args.steps or train["total_steps"])
    if args.smoke:
        total = int(args.steps or train.get("smoke_steps", SMOKE_STEPS))
        if kind in LOCAL_KINDS:
            env_kwargs["max_steps"] = min(int(env_kwargs.get("max_steps", 1800)), SMOKE_MAX_STEPS)
    num_envs = int(args.num_envs or train["num_envs"])
    batch = int(train["batch"])
    if batch % num_envs != 0:
        raise ConfigError(f"batch {batch} is not a multiple of num_envs {num_envs}")
    threads = int(train.get("torch_threads", 1))
    torch.set_num_threads(threads)
    set_random_seed(seed)

    hyper = dict(cfg["hyperparameters"])
    gamma = float(hyper.get("gamma", 0.99))
    venv = make_env(kind, num_envs, seed, env_kwargs, train, gamma)
    discrete = not hasattr(venv.action_space, "low")
    obs_size = int(venv.observation_space.shape[0])
    action_size = int(venv.action_space.n if discrete else venv.action_space.shape[0])
    layout = None
    try:
        layout = venv.get_attr("observation_layout", [0])[0]
    except (AttributeError, KeyError, IndexError, TypeError):
        layout = None
    if kind.startswith("gym:"):
        space = venv.observation_space
        finite = np.clip(np.concatenate([space.low, space.high]), -1e9, 1e9)
        lo, hi = float(finite.min()), float(finite.max())
        layout = layout or [{"name": "obs", "count": obs_size, "low": lo, "high": hi}]
    sidecar_kind = kind[4:] if kind.startswith("gym:") else kind
    if sidecar_kind in ("search", "transit", "global"):
        location = str(env_kwargs.get("location", "index")) if sidecar_kind == "global" else "index"
        layout = layout or sidecar.observation_layout(sidecar_kind, obs_size, location)
    else:
        sidecar_kind = "global" if discrete else "search"
    algo_cls = _algorithm(train["algorithm"])
    pkw = policy_kwargs(cfg["policy"])
    try:
        model = algo_cls(
            "MlpPolicy",
            venv,
            n_steps=batch // num_envs,
            seed=seed,
            device="cpu",
            verbose=0,
            policy_kwargs=pkw,
            **hyper,
        )
    except TypeError as e:
        raise ConfigError(f"[hyperparameters] not accepted by {train['algorithm']}: {e}") from e
    iterations = math.ceil(total / batch)
    print(
        f"training {name}: {kind} env {env_kwargs}, {train['algorithm']} {hyper}, "
        f"net {pkw['net_arch']}, {num_envs} envs x {batch // num_envs} steps = batch {batch}, "
        f"{iterations} iterations ({iterations * batch} steps), seed {seed}, "
        f"torch threads {threads}",
        flush=True,
    )
    progress = make_progress(iterations * batch, args.log_every)
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, callback=progress, progress_bar=False)
    wall_s = time.perf_counter() - t0
    steps = int(model.num_timesteps)
    print(f"trained {steps} steps in {wall_s:.1f} s ({steps / wall_s:.0f} steps/s)", flush=True)

    os.makedirs(out_dir, exist_ok=True)
    onnx_path = os.path.join(out_dir, f"{name}.onnx")
    vec_norm = venv if hasattr(venv, "obs_rms") else None
    actor = export.actor_module(model.policy, discrete, vec_norm)
    export.export_onnx(actor, obs_size, onnx_path, discrete)
    space = venv.observation_space
    diff, n = export.verify_onnx(
        actor, onnx_path, np.asarray(space.low), np.asarray(space.high), seed
    )
    print(
        f"onnx {onnx_path}: onnxruntime vs torch max abs diff {diff:.3g} on a batch of {n}",
        flush=True,
    )

    rows = progress.rows
    last = next(
        (r["rolling_mean_return"] for r in reversed(rows) if not _isnan(r["rolling_mean_return"])),
        None,
    )
    hyperparameters = {
        **hyper,
        "n_steps": batch // num_envs,
        "num_envs": num_envs,
        "batch": batch,
        "net_arch": pkw["net_arch"],
        "activation": cfg["policy"].get("activation", "tanh"),
        **{k: cfg["policy"][k] for k in ("log_std_init", "ortho_init") if k in cfg["policy"]},
        "normalize_obs": bool(train.get("normalize_obs", False)),
        "normalize_reward": bool(train.get("normalize_reward", False)),
    }
    training = {
        "vehicle_model": env_kwargs.get("model"),
        "environment": {"kind": sidecar_kind, **env_kwargs},
        "algorithm": train["algorithm"],
        "hyperparameters": hyperparameters,
        "seed": seed,
        "steps": steps,
        "wall_time_s": round(wall_s, 1),
        "steps_per_s": round(steps / wall_s, 1),
        "torch_threads": threads,
        "command": command,
        "config": args.config,
        "smoke": bool(args.smoke or cfg.get("smoke", False)),
        "final_mean_return": None if last is None else round(float(last), 3),
        "versions": _versions(),
    }
    doc = sidecar.build_sidecar(
        name=name,
        kind=sidecar_kind,
        onnx_path=onnx_path,
        obs_size=obs_size,
        action_size=action_size,
        training=training,
        room_kinds=cfg.get("room_kinds"),
        observation=layout,
    )
    json_path = os.path.join(out_dir, f"{name}.json")
    sidecar.write_sidecar(json_path, doc)
    curve_dir = os.path.join(out_dir, "training")
    written = write_curve(rows, name, curve_dir)
    if args.save_model:
        model.save(os.path.join(curve_dir, f"{name}.zip"))
        written.append(os.path.join(curve_dir, f"{name}.zip"))
    venv.close()
    print(f"wrote {onnx_path} {json_path} " + " ".join(written), flush=True)
    return onnx_path, json_path, written


def default_out_dir(out_dir: Optional[str], smoke: bool) -> str:
    """``--out-dir`` when given; else a fresh temporary folder for a smoke run (``--smoke`` or a
    ``smoke = true`` config), so that CI never writes into ``policies/``; else ``policies``."""
    if out_dir:
        return out_dir
    if smoke:
        return tempfile.mkdtemp(prefix="scoutflow-smoke-")
    return "policies"


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m scoutflow.train",
        description="Train one Scoutflow policy from its TOML config; write ONNX, sidecar, curve.",
    )
    p.add_argument("config", help="policies/configs/NAME.toml")
    p.add_argument("--steps", type=int, help="total env steps (default: the config's total_steps)")
    p.add_argument(
        "--out-dir",
        help="where NAME.onnx and NAME.json go (default: policies; smoke runs: a temporary folder)",
    )
    p.add_argument(
        "--smoke",
        action="store_true",
        help=f"{SMOKE_STEPS} steps on short episodes, into a temporary folder",
    )
    p.add_argument("--seed", type=int, help="override the config's seed")
    p.add_argument("--num-envs", type=int, help="override [train] num_envs (batch stays)")
    p.add_argument("--log-every", type=int, default=1, help="print every N iterations (default 1)")
    p.add_argument(
        "--save-model", action="store_true", help="also save the SB3 model zip under training/"
    )
    p.add_argument("--record-command", help=argparse.SUPPRESS)
    return p.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    command = args.record_command or "python -m scoutflow.train " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)
    )
    out_dir = default_out_dir(args.out_dir, bool(args.smoke or cfg["smoke"]))
    try:
        train_and_export(cfg, args, out_dir, command)
    except (ConfigError, RuntimeError, ValueError) as e:
        print(f"error: {args.config}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
