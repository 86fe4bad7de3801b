"""Imitate the scripted search expert (DART): ``python -m scoutflow.imitate CONFIG.toml``.

DART (Laskey et al. 2017): the expert flies with Gaussian noise injected into its actions, every
visited observation is labelled with the expert's clean action, and an MLP learns the labels by
regression. The data set is made in Rust (``scoutflow collect search``: rows of
47 + 3 little-endian f32 and a JSON header); this script trains the MLP (obs 47 -> 64 -> 64 -> 3,
tanh; fixed input normalisation from the data baked into the graph; target = action / 0.25;
MSE; Adam), then writes, with the training pipeline's own code (``scoutflow.export``,
``scoutflow.sidecar``):

- ``NAME.onnx``: ``action`` = clip(net(normalise(obs)), -1, 1) x 0.25, checked against torch;
- ``NAME.json``: the sidecar, ``training.algorithm = "dart"``;
- ``training/NAME-loss.csv`` / ``.png``: training and validation loss per epoch.

``--collect`` runs the config's ``[dataset] collect`` command first when the data set is
missing (``{prefix}`` in that command stands for the data set prefix). ``--dataset PREFIX`` reads
(and collects) another data set than the config's ``[dataset] prefix``. ``--eval-episodes N``
flies the exported policy closed loop in ``scoutflow.SearchEnv`` (onnxruntime) and prints true
coverage and collisions. A config with ``smoke = true`` (``policies/configs/smoke-dart.toml``) is
a CI smoke run: into a temporary folder unless ``--out-dir`` is given, and its sidecar says
``"smoke": true``. See docs/imitation.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.9/3.10
    import tomli as tomllib

OBS_SIZE = 47
ACTION_SIZE = 3


class ImitateError(ValueError):
    """A config or data set that cannot be imitated from; the message names the file."""


def load_dataset(prefix: str):
    """(obs [n, 47], actions [n, 3], header) of a ``scoutflow collect`` data set."""
    import numpy as np

    try:
        with open(prefix + ".json", encoding="utf-8") as f:
            header = json.load(f)
    except OSError as e:
        raise ImitateError(f"{prefix}.json: cannot read the data set header: {e.strerror}") from e
    except json.JSONDecodeError as e:
        raise ImitateError(f"{prefix}.json: not valid JSON: {e}") from e
    for key in ("rows", "obs_len", "action_len", "episodes", "sigma", "expert", "seed", "command"):
        if key not in header:
            raise ImitateError(f"{prefix}.json: the data set header lacks `{key}`")
    if int(header["obs_len"]) != OBS_SIZE or int(header["action_len"]) != ACTION_SIZE:
        raise ImitateError(
            f"{prefix}.json: rows of {header['obs_len']} + {header['action_len']} values, "
            f"expected {OBS_SIZE} + {ACTION_SIZE} (search observation, action)"
        )
    width = int(header["obs_len"]) + int(header["action_len"])
    try:
        rows = np.fromfile(prefix + ".bin", dtype="<f4")
    except OSError as e:
        raise ImitateError(f"{prefix}.bin: cannot read the data set: {e.strerror}") from e
    if rows.size != int(header["rows"]) * width:
        raise ImitateError(
            f"{prefix}.bin has {rows.size} values, header says {header['rows']} rows of {width}"
        )
    if int(header["rows"]) < 2:
        raise ImitateError(f"{prefix}: {header['rows']} rows, too few to train on")
    rows = rows.reshape(-1, width)
    return rows[:, : header["obs_len"]].copy(), rows[:, header["obs_len"] :].copy(), header


def collect_command(collect: str, prefix: str) -> List[str]:
    """The ``[dataset] collect`` command as arguments, ``{prefix}`` replaced by ``prefix``."""
    return [w.replace("{prefix}", prefix) for w in shlex.split(collect)]


def build_model(mean, std, hidden: List[int]):
    """The exported module: fixed normalisation -> tanh MLP -> clip(-1, 1) x 0.25."""
    import torch
    from torch import nn

    from .export import ACTION_SCALE, ObsNormalizer

    class Imitator(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            # ObsNormalizer: (obs - mean) / sqrt(var + eps), clipped; eps 0 and var = std^2.
            self.normalizer = ObsNormalizer(mean, std**2, 0.0, 10.0)
            layers: List[nn.Module] = []
            width = OBS_SIZE
            for h in hidden:
                layers += [nn.Linear(width, h), nn.Tanh()]
                width = h
            layers.append(nn.Linear(width, ACTION_SIZE))
            self.net = nn.Sequential(*layers)

        def raw(self, obs: torch.Tensor) -> torch.Tensor:
            return self.net(self.normalizer(obs))

        def forward(self, obs: torch.Tensor) -> torch.Tensor:  # noqa: D102
            return torch.clamp(self.raw(obs), -1.0, 1.0) * ACTION_SCALE

    return Imitator()


def train(cfg: Dict[str, Any], obs, act, seed: int, log):
    """Fits the MLP; returns (module, rows of per-epoch losses, optimiser steps)."""
    import numpy as np
    import torch

    from .export import ACTION_SCALE

    t = cfg.get("train", {})
    hidden = list(cfg.get("policy", {}).get("hidden", [64, 64]))
    epochs = int(t.get("epochs", 8))
    batch = int(t.get("batch_size", 1024))
    lr = float(t.get("learning_rate", 1e-3))
    val_frac = float(t.get("val_fraction", 0.05))
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean = obs.mean(axis=0)
    std = np.maximum(obs.std(axis=0), 1e-3)
    model = build_model(mean, std, hidden)
    x = torch.from_numpy(obs)
    y = torch.from_numpy(np.clip(act / ACTION_SCALE, -1.0, 1.0).astype(np.float32))
    perm = rng.permutation(len(obs))
    n_val = int(len(obs) * val_frac)
    val_idx, tr_idx = torch.from_numpy(perm[:n_val]), torch.from_numpy(perm[n_val:])
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    steps_per_epoch = (len(tr_idx) + batch - 1) // batch
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch)
    rows, steps = [], 0
    for epoch in range(1, epochs + 1):
        t0 = time.perf_counter()
        order = tr_idx[torch.from_numpy(rng.permutation(len(tr_idx)))]
        total, count = 0.0, 0
        model.train()
        for s in range(0, len(order), batch):
            idx = order[s : s + batch]
            loss = torch.mean((model.raw(x[idx]) - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            steps += 1
            total += loss.item() * len(idx)
            count += len(idx)
        model.eval()
        with torch.no_grad():
            pred = torch.clamp(model.raw(x[val_idx]), -1.0, 1.0)
            val = float(torch.mean((pred - y[val_idx]) ** 2)) if n_val else float("nan")
        rows.append({"epoch": epoch, "train_mse": total / max(count, 1), "val_mse": val})
        log(
            f"epoch {epoch}/{epochs}: train mse {total / max(count, 1):.5f}, val mse {val:.5f} "
            f"(normalised action units), {time.perf_counter() - t0:.1f} s"
        )
    return model.eval(), rows, steps, {"hidden": hidden, "epochs": epochs, "batch_size": batch,
                                        "learning_rate": lr, "lr_schedule": "cosine",
                                        "val_fraction": val_frac, "activation": "tanh",
                                        "loss": "mse on action / 0.25"}


def write_curve(rows, name: str, folder: str) -> List[str]:
    """The loss curve as CSV and, with ``scoutflow.render_chart``, as PNG."""
    os.makedirs(folder, exist_ok=True)
    csv_path = os.path.join(folder, f"{name}-loss.csv")
    with open(csv_path, "w", encoding="utf-8") as f:
        f.write("epoch,train_mse,val_mse\n")
        for r in rows:
            f.write(f"{r['epoch']},{r['train_mse']:.6g},{r['val_mse']:.6g}\n")
    written = [csv_path]
    try:
        from scoutflow import render_chart
    except ImportError:
        return written
    png = os.path.join(folder, f"{name}-loss.png")
    xs = [float(r["epoch"]) for r in rows]
    render_chart(png, f"{name}: imitation loss", "epoch", "MSE (action / 0.25)",
                 [("train", xs, [r["train_mse"] for r in rows]),
                  ("validation", xs, [r["val_mse"] for r in rows])])
    return written + [png]


def closed_loop(onnx_path: str, episodes: int, seed: int, env_kwargs: Dict[str, Any], log):
    """Flies the ONNX policy in ``scoutflow.SearchEnv``; returns mean true area and collisions."""
    import numpy as np
    import onnxruntime as ort

    from scoutflow import SearchEnv

    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    results = {}
    for room_gen in ("empty", "one-obstacle"):
        for noisy in (False, True):
            env = SearchEnv(**{**env_kwargs, "room_gen": room_gen, "noisy": noisy, "random_size": False, "random_shapes": False})
            areas, coll = [], 0
            for ep in range(episodes):
                obs, _ = env.reset(seed=seed + 1000 * ep + 1)
                info = {"progress": 0.0}
                done = False
                while not done:
                    (a,) = sess.run(None, {"obs": obs[None, :].astype(np.float32)})
                    obs, _, term, trunc, info = env.step(a[0] / 0.25)
                    done = term or trunc
                    coll += int(bool(info.get("collision", False)))
                areas.append(100.0 * float(info.get("progress", 0.0)))
            key = f"{room_gen}/{'noisy' if noisy else 'clean'}"
            results[key] = {"episodes": episodes, "mean_area_pct": round(float(np.mean(areas)), 2),
                            "min_area_pct": round(float(np.min(areas)), 2), "collisions": coll}
            log(f"closed loop {key}: {results[key]}")
    return results


def load_config(path: str) -> Dict[str, Any]:
    """Reads an imitation config (TOML) and checks the keys this script needs."""
    try:
        with open(path, "rb") as f:
            cfg = tomllib.load(f)
    except OSError as e:
        raise ImitateError(f"{path}: cannot read: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise ImitateError(f"{path}: not valid TOML: {e}") from e
    ds = cfg.get("dataset")
    if not isinstance(ds, dict) or not isinstance(ds.get("prefix"), str):
        raise ImitateError(f"{path}: missing key `prefix` in [dataset]")
    cfg.setdefault("smoke", False)
    if not isinstance(cfg["smoke"], bool):
        raise ImitateError(f"{path}: top-level key `smoke` must be true or false")
    return cfg


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m scoutflow.imitate", description=__doc__.split("\n")[0]
    )
    p.add_argument("config", help="policies/configs/NAME.toml")
    p.add_argument(
        "--out-dir",
        help="where NAME.onnx/.json go (default: policies; smoke configs: a temporary folder)",
    )
    p.add_argument("--dataset", help="data set prefix (default: the config's [dataset] prefix)")
    p.add_argument("--collect", action="store_true", help="run [dataset] collect if missing")
    p.add_argument("--epochs", type=int, help="override [train] epochs")
    p.add_argument("--eval-episodes", type=int, default=0, help="closed-loop check, per cell")
    return p.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    try:
        return run(args, argv)
    except (ImitateError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except subprocess.CalledProcessError as e:
        print(f"error: {args.config}: the collect command failed ({e})", file=sys.stderr)
        return 1


def run(args: argparse.Namespace, argv: Optional[List[str]]) -> int:
    """Collects (if asked), trains, exports and writes the sidecar and loss curve."""
    import numpy as np
    import torch

    from . import export, sidecar

    cfg = load_config(args.config)
    name = cfg.get("name", os.path.splitext(os.path.basename(args.config))[0])
    seed = int(cfg.get("seed", 0))
    # The closed-loop check resets episode ep with seed + 1000 ep + 1 (tuning seeds only).
    from .seeds import check_tuning_seeds
    check_tuning_seeds(f"imitate {name}", seed, 1000 * max(int(getattr(args, "eval_episodes", 0) or 0), 1) + 2)
    if args.epochs:
        cfg.setdefault("train", {})["epochs"] = args.epochs
    if args.out_dir is None:
        args.out_dir = (
            tempfile.mkdtemp(prefix="scoutflow-smoke-") if cfg["smoke"] else "policies"
        )
    torch.set_num_threads(int(cfg.get("train", {}).get("torch_threads", 1)))
    ds = cfg["dataset"]
    prefix = args.dataset or ds["prefix"]
    if not os.path.exists(prefix + ".bin"):
        if not args.collect or "collect" not in ds:
            raise ImitateError(
                f"{prefix}.bin: no data set; run with --collect (the config's [dataset] collect: "
                f"{ds.get('collect', 'none given')!r})"
            )
        cmd = collect_command(ds["collect"], prefix)
        os.makedirs(os.path.dirname(prefix) or ".", exist_ok=True)
        print(f"collecting: {shlex.join(cmd)}", flush=True)
        subprocess.run(cmd, check=True)
    obs, act, header = load_dataset(prefix)
    print(f"dataset {prefix}: {len(obs)} rows, {header['episodes']} episodes, sigma "
          f"{header['sigma']}, expert {header['expert']}", flush=True)
    t0 = time.perf_counter()
    model, rows, steps, hyper = train(cfg, obs, act, seed, lambda m: print(m, flush=True))
    wall_s = time.perf_counter() - t0
    os.makedirs(args.out_dir, exist_ok=True)
    onnx_path = os.path.join(args.out_dir, f"{name}.onnx")
    export.export_onnx(model, OBS_SIZE, onnx_path, discrete=False)
    layout = sidecar.observation_layout("search", OBS_SIZE)
    low = np.concatenate([[b["low"]] * b["count"] for b in layout]).astype(np.float32)
    high = np.concatenate([[b["high"]] * b["count"] for b in layout]).astype(np.float32)
    diff, n = export.verify_onnx(model, onnx_path, low, high, seed)
    print(f"onnx {onnx_path}: onnxruntime vs torch max abs diff {diff:.3g} on {n}", flush=True)
    command = "python -m scoutflow.imitate " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    env_kwargs = dict(cfg.get("env", {}))
    evaluation = None
    if args.eval_episodes > 0:
        evaluation = closed_loop(onnx_path, args.eval_episodes, seed, env_kwargs,
                                 lambda m: print(m, flush=True))
    training = {
        "vehicle_model": env_kwargs.get("model", "iris"),
        "environment": {"kind": "search", **env_kwargs},
        "algorithm": "dart",
        "expert": header["expert"],
        "hyperparameters": {**hyper, "noise_sigma": header["sigma"]},
        "dataset": {"prefix": prefix, "rows": int(header["rows"]), "episodes": header["episodes"],
                    "seed": header["seed"], "sigma": header["sigma"],
                    "expert_mean_area_pct": header.get("mean_area_pct"),
                    "collection_wall_time_s": round(float(header.get("wall_time_s", 0.0)), 1),
                    "command": header["command"]},
        "seed": seed,
        "steps": steps,
        "samples_seen": steps * hyper["batch_size"],
        "wall_time_s": round(wall_s, 1),
        "final_train_mse": round(rows[-1]["train_mse"], 6),
        # No held-out rows (a tiny data set): NaN, which JSON cannot hold, becomes null.
        "final_val_mse": None if math.isnan(rows[-1]["val_mse"]) else round(rows[-1]["val_mse"], 6),
        "command": command,
        "config": args.config,
        "smoke": cfg["smoke"],
        "closed_loop_check": evaluation,
    }
    doc = sidecar.build_sidecar(name=name, kind="search", onnx_path=onnx_path, obs_size=OBS_SIZE,
                                action_size=ACTION_SIZE, training=training,
                                room_kinds=cfg.get("room_kinds"), observation=layout)
    json_path = os.path.join(args.out_dir, f"{name}.json")
    sidecar.write_sidecar(json_path, doc)
    written = write_curve(rows, name, os.path.join(args.out_dir, "training"))
    print(f"trained in {wall_s:.1f} s; wrote {onnx_path} {json_path} " + " ".join(written),
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
