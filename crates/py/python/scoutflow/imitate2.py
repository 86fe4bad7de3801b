"""DART imitation for search *and* transit policies: ``python -m scoutflow.imitate2 CONFIG.toml``.

The sibling of ``scoutflow.imitate`` (whose pipeline it follows: fixed input normalisation baked
into the graph, tanh MLP, target = action / 0.25, MSE, Adam with cosine decay, ONNX export and
sidecar with the pipeline's own ``scoutflow.export`` / ``scoutflow.sidecar``) with three
additions (docs/imitation.md, "One-obstacle and transit DART of the new expert"):

- ``kind = "transit"``: 48-value transit observations (``dart_transit_collect``), sidecar kind
  transit; the bearing (index 44) is also fed to the net as (sin, cos), inside the graph;
- ``[train] hazard_weight`` / ``hazard_scale_m``: rows whose smallest hazard ray d is short get
  weight 1 + hazard_weight * exp(-d / hazard_scale_m) in the loss (near-wall states, where the
  collisions happen, count more);
- ``[dataset] extra = [PREFIX, ...]``: more data sets appended to the first (aggregation of
  DAgger-style rounds or of seeds);
- target labels (data sets of format ``scoutflow-dart-target/1``, ``dart_collect_* ... target``):
  the rows hold the setpoint the expert's clean action leads to; the net learns that target
  velocity (/ 0.5) and the graph's action is the step toward it from the *measured* velocity in
  the observation: ``action = clip(step_gain x (target - velocity), -0.25, 0.25)``
  (``[train] step_gain``, default 1). The action label depends on the setpoint in force, which
  the observation lacks; the target does not (docs/imitation.md, fix 1).

No closed-loop check here: evaluate with ``scoutflow eval case1 --policy X.onnx`` /
``scoutflow eval case2 --policy X.onnx`` (the SPEC.md protocol in Rust) ``--figures EVAL.json``, then
``python -m scoutflow.imitate2 attach NAME.json EVAL.json`` puts those figures into the sidecar's
``training.closed_loop_check`` (where ``scoutflow.imitate`` puts its Python check).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import time
from typing import Any, Dict, List, Optional

from .imitate import ImitateError, load_config, write_curve

ACTION_SIZE = 3
OBS_SIZES = {"search": 47, "transit": 48}
BEARING_INDEX = 44


def load_rows(prefix: str, obs_size: int):
    """(obs [n, obs_size], actions [n, 3], header) of one data set."""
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
    if int(header["obs_len"]) != obs_size or int(header["action_len"]) != ACTION_SIZE:
        raise ImitateError(
            f"{prefix}.json: rows of {header['obs_len']} + {header['action_len']} values, "
            f"expected {obs_size} + {ACTION_SIZE}"
        )
    width = obs_size + ACTION_SIZE
    try:
        rows = np.fromfile(prefix + ".bin", dtype="<f4")
    except OSError as e:
        raise ImitateError(f"{prefix}.bin: cannot read the data set: {e.strerror}") from e
    if rows.size != int(header["rows"]) * width:
        raise ImitateError(
            f"{prefix}.bin has {rows.size} values, header says {header['rows']} rows of {width}"
        )
    rows = rows.reshape(-1, width)
    return rows[:, :obs_size].copy(), rows[:, obs_size:].copy(), header


TARGET_SCALE = 0.5


HAZARD_RAYS = 36


def ray_periods(cfg: Dict[str, Any]) -> List[float]:
    """``[policy] ray_period_m`` (one length or a list) as a list of lengths; ``[]`` when
    absent. A value that is not a positive length is an ``ImitateError`` naming it."""
    period = cfg.get("policy", {}).get("ray_period_m")
    if period is None:
        return []
    periods = period if isinstance(period, list) else [period]
    try:
        out = [float(p) for p in periods]
    except (TypeError, ValueError) as e:
        raise ImitateError(f"[policy] ray_period_m = {periods!r}: not lengths") from e
    if not out or not all(p > 0 and math.isfinite(p) for p in out):
        raise ImitateError(f"[policy] ray_period_m = {periods!r}: must be positive lengths")
    return out


def build_model(mean, std, hidden: List[int], obs_size: int, bearing: bool,
                target: bool = False, step_gain: float = 1.0,
                ray_period_m: Optional[List[float]] = None):
    """Normalisation (+ bearing sin/cos for transit) -> tanh MLP -> clip(-1, 1) x 0.25; with
    ``target``: the MLP's output x 0.5 is a target velocity and the action is the clipped step
    from the observation's velocity block (its last 3 values) toward it. With
    ``ray_period_m`` (``[policy] ray_period_m``, one length or a list) the net also gets sin
    and cos of 2 pi x ray / period for each of the 36 hazard rays and each period, inside the
    graph: a lattice of lanes spaced that far apart (the lane search's 2 r) is then linear in
    the inputs, and twice that period tells a lane from its neighbours."""
    import torch
    from torch import nn

    from .export import ACTION_SCALE, ObsNormalizer

    class Imitator(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.normalizer = ObsNormalizer(mean, std**2, 0.0, 10.0)
            layers: List[nn.Module] = []
            periods = list(ray_period_m or [])
            width = obs_size + (2 if bearing else 0) + 2 * HAZARD_RAYS * len(periods)
            for h in hidden:
                layers += [nn.Linear(width, h), nn.Tanh()]
                width = h
            layers.append(nn.Linear(width, ACTION_SIZE))
            self.net = nn.Sequential(*layers)

        def raw(self, obs: torch.Tensor) -> torch.Tensor:
            x = self.normalizer(obs)
            if bearing:
                b = obs[:, BEARING_INDEX : BEARING_INDEX + 1]
                x = torch.cat([x, torch.sin(b), torch.cos(b)], dim=1)
            for period in ray_period_m or []:
                phase = obs[:, :HAZARD_RAYS] * (2.0 * math.pi / period)
                x = torch.cat([x, torch.sin(phase), torch.cos(phase)], dim=1)
            return self.net(x)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:  # noqa: D102
            if target:
                goal = torch.clamp(self.raw(obs), -1.0, 1.0) * TARGET_SCALE
                step = step_gain * (goal - obs[:, obs_size - 3 : obs_size])
                return torch.clamp(step, -ACTION_SCALE, ACTION_SCALE)
            return torch.clamp(self.raw(obs), -1.0, 1.0) * ACTION_SCALE

    return Imitator()


def train(cfg: Dict[str, Any], obs, act, obs_size: int, bearing: bool, seed: int, log,
          target: bool = False, init: Optional[str] = None):
    """Fits the MLP with per-row weights; returns (module, loss rows, steps, hyperparameters).
    With ``init`` (an earlier policy file of the same config) the net starts from its weights
    and keeps its normalisation: a DAgger round's fine-tuning."""
    import numpy as np
    import torch

    from .export import ACTION_SCALE

    t = cfg.get("train", {})
    hidden = list(cfg.get("policy", {}).get("hidden", [256, 256]))
    epochs = int(t.get("epochs", 20))
    batch = int(t.get("batch_size", 1024))
    lr = float(t.get("learning_rate", 2e-3))
    val_frac = float(t.get("val_fraction", 0.05))
    hz_w = float(t.get("hazard_weight", 0.0))
    hz_s = float(t.get("hazard_scale_m", 0.3))
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean = obs.mean(axis=0)
    std = np.maximum(obs.std(axis=0), 1e-3)
    step_gain = float(t.get("step_gain", 1.0))
    period = ray_periods(cfg) or None
    model = build_model(mean, std, hidden, obs_size, bearing, target, step_gain, period)
    model.ray_period_m = period
    if init:
        from .memory import weights_of_onnx

        model.load_state_dict(weights_of_onnx(init, model.state_dict()))
    x = torch.from_numpy(obs)
    scale = TARGET_SCALE if target else ACTION_SCALE
    y = torch.from_numpy(np.clip(act / scale, -1.0, 1.0).astype(np.float32))
    d_min = obs[:, :36].min(axis=1)
    w_np = 1.0 + hz_w * np.exp(-d_min / max(hz_s, 1e-6))
    w = torch.from_numpy((w_np / w_np.mean()).astype(np.float32))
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
            err = ((model.raw(x[idx]) - y[idx]) ** 2).mean(dim=1)
            loss = torch.mean(err * w[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            steps += 1
            total += float(err.detach().mean()) * len(idx)
            count += len(idx)
        model.eval()
        with torch.no_grad():
            pred = torch.clamp(model.raw(x[val_idx]), -1.0, 1.0)
            val = float(torch.mean((pred - y[val_idx]) ** 2)) if n_val else float("nan")
        rows.append({"epoch": epoch, "train_mse": total / max(count, 1), "val_mse": val})
        log(f"epoch {epoch}/{epochs}: train mse {total / max(count, 1):.5f}, val mse {val:.5f} "
            f"(normalised action units), {time.perf_counter() - t0:.1f} s")
    hyper = {"hidden": hidden, "epochs": epochs, "batch_size": batch, "learning_rate": lr,
             "lr_schedule": "cosine", "val_fraction": val_frac, "activation": "tanh",
             "loss": "mse on action / 0.25", "hazard_weight": hz_w, "hazard_scale_m": hz_s,
             "bearing_sin_cos": bearing,
             **({"ray_period_m": period} if period else {}),
             "label": "target" if target else "action",
             **({"step_gain": step_gain} if target else {}),
             **({"init": init} if init else {})}
    return model.eval(), rows, steps, hyper


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m scoutflow.imitate2",
                                description=__doc__.split("\n")[0])
    p.add_argument("config", help="policies/configs/NAME.toml")
    p.add_argument("--out-dir", default="policies", help="where NAME.onnx/.json go")
    p.add_argument("--epochs", type=int, help="override [train] epochs")
    p.add_argument("--evaluation", help="a JSON file of Rust evaluation figures for the sidecar")
    p.add_argument("--weights", help="also write the MLP as JSON here (for dart_collect_dagger)")
    p.add_argument("--init", help="start from the weights (and, for an MLP, the "
                   "normalisation) of this policy file of the same config (NAME.onnx of an "
                   "earlier run; a DAgger round's fine-tuning), not from a random net")
    return p.parse_args(argv)


def write_weights(model, path: str, target: bool, step_gain: float) -> None:
    """The MLP as JSON: mean, std, clip, (weight, bias) per layer, label mode (search only)."""
    from .export import ACTION_SCALE

    norm = model.normalizer
    layers = [(m.weight.detach().tolist(), m.bias.detach().tolist())
              for m in model.net if hasattr(m, "weight")]
    doc = {"mean": norm.mean.tolist(), "std": (1.0 / norm.inv_std).tolist(), "clip": norm.clip,
           "layers": layers, "target": target, "target_scale": TARGET_SCALE,
           "action_scale": ACTION_SCALE, "step_gain": step_gain,
           "ray_period_m": getattr(model, "ray_period_m", None)}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f)


def weights_from_onnx(onnx_path: str, out: str, step_gain: Optional[float]) -> int:
    """``write_weights`` from an exported graph's initializers (``STEP_GAIN`` given: the graph
    is a target-label one)."""
    import onnx
    from onnx import numpy_helper

    from .export import ACTION_SCALE

    try:
        init = {i.name: numpy_helper.to_array(i) for i in onnx.load(onnx_path).graph.initializer}
    except OSError as e:
        print(f"error: {onnx_path}: {e}", file=sys.stderr)
        return 2
    idx = sorted(int(k.split(".")[1]) for k in init if k.startswith("net.") and k.endswith("weight"))
    doc = {"mean": init["normalizer.mean"].tolist(),
           "std": (1.0 / init["normalizer.inv_std"]).tolist(), "clip": 10.0,
           "layers": [(init[f"net.{i}.weight"].tolist(), init[f"net.{i}.bias"].tolist())
                      for i in idx],
           "target": step_gain is not None, "target_scale": TARGET_SCALE,
           "action_scale": ACTION_SCALE, "step_gain": step_gain or 1.0}
    with open(out, "w", encoding="utf-8") as f:
        json.dump(doc, f)
    print(f"wrote {out}")
    return 0


def attach(sidecar_path: str, evaluation_path: str) -> int:
    """Sets ``training.closed_loop_check`` of a sidecar to the figures of a Rust evaluation."""
    from . import sidecar

    try:
        with open(sidecar_path, encoding="utf-8") as f:
            doc = json.load(f)
        with open(evaluation_path, encoding="utf-8") as f:
            evaluation = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not isinstance(doc.get("training"), dict):
        print(f"error: {sidecar_path}: no `training` object", file=sys.stderr)
        return 2
    doc["training"]["closed_loop_check"] = evaluation
    sidecar.write_sidecar(sidecar_path, doc)
    print(f"attached {evaluation_path} to {sidecar_path}")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Trains, exports and writes the sidecar and loss curve (or, ``attach SIDECAR EVAL``,
    attaches evaluation figures)."""
    import numpy as np
    import torch

    from . import export, memory, sidecar

    raw = sys.argv[1:] if argv is None else argv
    if raw[:1] == ["weights"]:
        if len(raw) not in (3, 4):
            print("usage: python -m scoutflow.imitate2 weights POLICY.onnx OUT.json [STEP_GAIN]",
                  file=sys.stderr)
            return 2
        return weights_from_onnx(raw[1], raw[2], float(raw[3]) if len(raw) == 4 else None)
    if raw[:1] == ["attach"]:
        if len(raw) != 3:
            print("usage: python -m scoutflow.imitate2 attach SIDECAR.json EVAL.json",
                  file=sys.stderr)
            return 2
        return attach(raw[1], raw[2])
    args = parse_args(argv)
    try:
        cfg = load_config(args.config)
        kind = cfg.get("kind", "search")
        if kind not in OBS_SIZES:
            raise ImitateError(f"{args.config}: kind {kind!r} is not search or transit")
        obs_size = OBS_SIZES[kind]
        name = cfg.get("name", os.path.splitext(os.path.basename(args.config))[0])
        seed = int(cfg.get("seed", 0))
        from .seeds import check_tuning_seeds
        check_tuning_seeds("imitate2", seed, 1000 * 64 + 2)
        if args.epochs:
            cfg.setdefault("train", {})["epochs"] = args.epochs
        torch.set_num_threads(int(cfg.get("train", {}).get("torch_threads", 1)))
        prefixes = [cfg["dataset"]["prefix"]] + list(cfg["dataset"].get("extra", []))
        parts = [load_rows(p, obs_size) for p in prefixes]
    except (ImitateError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    obs = np.concatenate([p[0] for p in parts])
    act = np.concatenate([p[1] for p in parts])
    headers = [p[2] for p in parts]
    print(f"{len(obs)} rows from {prefixes}", flush=True)
    bearing = kind == "transit"
    formats = {h.get("format", "scoutflow-dart/1") for h in headers}
    if len(formats) != 1:
        print(f"error: {prefixes}: data sets of different label formats {sorted(formats)}",
              file=sys.stderr)
        return 2
    target = formats == {"scoutflow-dart-target/1"}
    recurrent = "memory" in cfg.get("policy", {})
    t0 = time.perf_counter()
    try:
        if recurrent:
            if kind != "search" or not target:
                raise ImitateError("[policy] memory needs a search data set with target labels")
            lengths = []
            for p, h in zip(prefixes, headers):
                if not h.get("episode_rows"):
                    raise ImitateError(f"{p}.json: no `episode_rows` (collect it again: a "
                                       "policy with memory learns from whole episodes)")
                lengths += [int(k) for k in h["episode_rows"]]
            model, rows, steps, hyper = memory.train_recurrent(
                cfg, obs, act, lengths, obs_size, seed, lambda m: print(m, flush=True),
                init=args.init)
        else:
            model, rows, steps, hyper = train(cfg, obs, act, obs_size, bearing, seed,
                                              lambda m: print(m, flush=True), target,
                                              init=args.init)
    except ImitateError as e:
        print(f"error: {args.config}: {e}", file=sys.stderr)
        return 2
    wall_s = time.perf_counter() - t0
    os.makedirs(args.out_dir, exist_ok=True)
    onnx_path = os.path.join(args.out_dir, f"{name}.onnx")
    layout = sidecar.observation_layout(kind, obs_size)
    low = np.concatenate([[b["low"]] * b["count"] for b in layout]).astype(np.float32)
    high = np.concatenate([[b["high"]] * b["count"] for b in layout]).astype(np.float32)
    if recurrent:
        memory.export_recurrent(model, obs_size, onnx_path)
        diff, n = memory.verify_recurrent(model, onnx_path, low, high, seed)
    else:
        export.export_onnx(model, obs_size, onnx_path, discrete=False)
        diff, n = export.verify_onnx(model, onnx_path, low, high, seed)
    print(f"onnx {onnx_path}: onnxruntime vs torch max abs diff {diff:.3g} on {n}", flush=True)
    if args.weights and recurrent:
        print("note: --weights is for memoryless MLPs; not written", flush=True)
    elif args.weights:
        write_weights(model, args.weights, target, hyper.get("step_gain", 1.0))
    evaluation = None
    if args.evaluation:
        with open(args.evaluation, encoding="utf-8") as f:
            evaluation = json.load(f)
    env_kwargs = dict(cfg.get("env", {}))
    command = "python -m scoutflow.imitate2 " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    training = {
        "vehicle_model": env_kwargs.get("model", "iris"),
        "environment": {"kind": kind, **env_kwargs},
        "algorithm": "dart",
        "expert": headers[0]["expert"],
        "hyperparameters": {**hyper, "noise_sigma": headers[0]["sigma"]},
        "dataset": [{"prefix": p, "rows": int(h["rows"]), "episodes": h["episodes"],
                     "seed": h["seed"], "sigma": h["sigma"],
                     "expert_mean_area_pct": h.get("mean_area_pct"),
                     "collection_wall_time_s": round(float(h.get("wall_time_s", 0.0)), 1),
                     "command": h["command"]} for p, h in zip(prefixes, headers)],
        "seed": seed,
        "steps": steps,
        "samples_seen": (hyper.pop("samples_seen") if "samples_seen" in hyper
                         else steps * hyper["batch_size"]),
        "wall_time_s": round(wall_s, 1),
        "final_train_mse": round(rows[-1]["train_mse"], 6),
        "final_val_mse": None if math.isnan(rows[-1]["val_mse"]) else round(rows[-1]["val_mse"], 6),
        "command": command,
        "config": args.config,
        "smoke": cfg["smoke"],
        "closed_loop_check": evaluation,
    }
    doc = sidecar.build_sidecar(name=name, kind=kind, onnx_path=onnx_path, obs_size=obs_size,
                                action_size=ACTION_SIZE, training=training,
                                room_kinds=cfg.get("room_kinds") if kind == "search" else None,
                                observation=layout)
    if recurrent:  # beside the graph's input and output, where the sidecar's reader looks
        doc = {k: v for item in doc.items() for k, v in
               ([item, ("state", memory.state_spec(model))] if item[0] == "output" else [item])}
    sidecar.write_sidecar(os.path.join(args.out_dir, f"{name}.json"), doc)
    written = write_curve(rows, name, os.path.join(args.out_dir, "training"))
    print(f"trained in {wall_s:.1f} s; wrote {onnx_path} " + " ".join(written), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
