"""Imitation (DART / DAgger) trainer for search and transit policies:
``python -m scoutflow.imitate CONFIG.toml``.

DART (Laskey et al. 2017): an expert flies with Gaussian noise injected into its actions, every
visited observation is labelled with the expert's clean action (or target velocity), and a net
learns the labels by regression; a DAgger round lets the learner fly and the expert label. The
data sets are made in Rust (``scoutflow collect KIND``: PREFIX.bin, rows of obs + 3 little-endian
f32, and the PREFIX.json header; ``scoutflow train`` collects and calls this module). This module
trains and exports, with the training pipeline's own code (``scoutflow.export``,
``scoutflow.sidecar``):

- ``NAME.onnx``: fixed input normalisation from the data baked into the graph -> tanh MLP ->
  ``action`` = clip(net, -1, 1) x 0.25, checked against torch by onnxruntime;
- ``NAME.json``: the sidecar (``training.algorithm``: ``--algorithm``, default ``dart``);
- ``training/NAME-loss.csv`` / ``.png``: training and validation loss per epoch;
- with ``--summary OUT.json``: name, files, rows, epochs, final losses, wall time and the loss
  per epoch (for a learning curve across DAgger rounds).

Usage::

    python -m scoutflow.imitate CONFIG.toml [--dataset PREFIX]... [--out-dir DIR] [--epochs N]
        [--learning-rate LR] [--init POLICY.onnx] [--weights W.json] [--evaluation EVAL.json]
        [--algorithm dart|dagger] [--command "STRING"] [--summary OUT.json]
    python -m scoutflow.imitate attach SIDECAR.json EVAL.json
    python -m scoutflow.imitate weights POLICY.onnx OUT.json [STEP_GAIN]

The config (policies/configs/*.toml, docs/imitation.md):

- ``kind = "search"`` (47 observation values) or ``"transit"`` (48; the bearing, index 44, is
  also fed to the net as (sin, cos), inside the graph);
- ``[dataset] prefix`` and ``extra = [PREFIX, ...]``: the data sets, the extra ones appended to
  the first (aggregation of DAgger rounds or of seeds). ``--dataset`` (repeatable, in order: the
  first is the primary) replaces both, and the ``[dataset]`` table is then optional;
- target labels (data sets of format ``scoutflow-dart-target/1``): the rows hold the setpoint
  the expert's clean action leads to; the net learns that target velocity (/ 0.5) and the
  graph's action is the step toward it from the *measured* velocity in the observation:
  ``action = clip(step_gain x (target - velocity), -0.25, 0.25)`` (``[train] step_gain``,
  default 1);
- ``[policy] hidden`` (default [256, 256]), ``ray_period_m`` (sin and cos of 2 pi x ray / period
  of each hazard ray, inside the graph), ``memory`` (a GRU policy, ``scoutflow.memory``);
- ``[train] epochs`` (20), ``batch_size`` (1024), ``learning_rate`` (0.002, cosine decay, Adam),
  ``val_fraction`` (0.05), ``torch_threads`` (1), ``hazard_weight`` / ``hazard_scale_m``
  (rows whose smallest hazard ray d is short get weight 1 + hazard_weight x exp(-d /
  hazard_scale_m) in the loss), ``reduction`` (below);
- ``smoke = true``: a CI smoke run, into a temporary folder unless ``--out-dir`` is given.

``[train] reduction`` selects how a batch's squared errors become the loss:
``"weighted-rows"`` (the default): the mean over rows of each row's mean error times its hazard
weight; ``"elements"``: the plain mean over every (row, component) error, no weights (what the
first DART trainer did; policies/search-iris-dart was trained so). The two are the same loss but
round differently in float32 on a batch whose size is not a power of two, so each config
reproduces its policy byte for byte only with its own.

``--init POLICY.onnx`` starts from the weights and the normalisation of an earlier policy of the
same config (a DAgger round's fine-tuning). ``--weights W.json`` also writes the MLP as JSON (the
Rust learner of ``scoutflow collect dagger``). ``--evaluation EVAL.json`` (``scoutflow eval ...
--figures EVAL.json``) goes into the sidecar's ``training.closed_loop_check``; ``attach`` puts
such figures into an existing sidecar; ``weights`` writes W.json from an exported MLP graph
(``STEP_GAIN`` given: a target-label graph). ``--command`` is recorded in the sidecar as the
command that made the policy (default: this module's command line).

Errors in the config, the data sets or the arguments are one ``error: ...`` line naming the
file, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional

ACTION_SIZE = 3
OBS_SIZES = {"search": 47, "transit": 48}
#: The search observation size (the first trainer's name for it).
OBS_SIZE = OBS_SIZES["search"]
BEARING_INDEX = 44
HAZARD_RAYS = 36
TARGET_SCALE = 0.5
TARGET_FORMAT = "scoutflow-dart-target/1"
ACTION_FORMAT = "scoutflow-dart/1"
#: ``[train] reduction`` values; the first is the default.
REDUCTIONS = ("weighted-rows", "elements")
ALGORITHMS = ("dart", "dagger")
PROG = "python -m scoutflow.imitate"


class ImitateError(ValueError):
    """A config or data set that cannot be imitated from; the message names the file."""


# ---------------------------------------------------------------------------------------------
# Config and data sets


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)
            and math.isfinite(float(v)))


def _table(cfg: Dict[str, Any], key: str, path: str) -> Dict[str, Any]:
    value = cfg.get(key, {})
    if not isinstance(value, dict):
        raise ImitateError(f"{path}: `{key}` must be a table ([{key}])")
    return value


#: [train] keys: (check, what it must be).
_TRAIN_CHECKS = {
    "epochs": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "batch_size": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "torch_threads": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "chunk": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "batch_episodes": (lambda v: _is_int(v) and v >= 1, "an integer >= 1"),
    "learning_rate": (lambda v: _is_number(v) and v > 0, "a positive number"),
    "val_fraction": (lambda v: _is_number(v) and 0 <= v < 1, "a number in [0, 1)"),
    "hazard_weight": (lambda v: _is_number(v) and v >= 0, "a number >= 0"),
    "hazard_scale_m": (lambda v: _is_number(v) and v > 0, "a positive length"),
    "step_gain": (_is_number, "a number"),
    "grad_clip": (lambda v: _is_number(v) and v > 0, "a positive number"),
    "reduction": (lambda v: v in REDUCTIONS, "one of " + ", ".join(f'"{r}"' for r in REDUCTIONS)),
}


def load_config(path: str, dataset_required: bool = True) -> Dict[str, Any]:
    """Reads an imitation config (TOML) and checks the keys this module reads (types and
    ranges; the message names the file and the key). ``dataset_required``: ``[dataset] prefix``
    must be given (it need not when the data sets come from ``--dataset``)."""
    from .train import read_toml

    cfg = read_toml(path, ImitateError)
    cfg.setdefault("smoke", False)
    if not isinstance(cfg["smoke"], bool):
        raise ImitateError(f"{path}: top-level key `smoke` must be true or false")
    if "name" in cfg and not (isinstance(cfg["name"], str) and cfg["name"]):
        raise ImitateError(f"{path}: top-level key `name` must be a non-empty string")
    if "seed" in cfg and not _is_int(cfg["seed"]):
        raise ImitateError(f"{path}: top-level key `seed` must be an integer")
    kind = cfg.get("kind", "search")
    if kind not in OBS_SIZES:
        raise ImitateError(f"{path}: kind {kind!r} is not search or transit")
    ds = _table(cfg, "dataset", path)
    if "prefix" in ds and not isinstance(ds["prefix"], str):
        raise ImitateError(f"{path}: [dataset] prefix must be a string")
    extra = ds.get("extra", [])
    if not (isinstance(extra, list) and all(isinstance(p, str) for p in extra)):
        raise ImitateError(f"{path}: [dataset] extra must be a list of data set prefixes")
    if dataset_required and "prefix" not in ds:
        raise ImitateError(f"{path}: no data set: missing key `prefix` in [dataset] (or give "
                           "--dataset PREFIX)")
    _table(cfg, "env", path)
    pol = _table(cfg, "policy", path)
    hidden = pol.get("hidden", [])
    if not (isinstance(hidden, list) and all(_is_int(h) and h >= 1 for h in hidden)):
        raise ImitateError(f"{path}: [policy] hidden = {hidden!r}: must be a list of layer "
                           "sizes >= 1")
    for key, value in _table(cfg, "train", path).items():
        if key in _TRAIN_CHECKS and not _TRAIN_CHECKS[key][0](value):
            raise ImitateError(f"{path}: [train] {key} = {value!r}: must be "
                               f"{_TRAIN_CHECKS[key][1]}")
    return cfg


def _no_dataset(prefix: str) -> ImitateError:
    return ImitateError(f"{prefix}.bin: no data set (collect one with `scoutflow collect`, or "
                        "let `scoutflow train` collect it)")


def load_rows(prefix: str, obs_size: int):
    """(obs [n, obs_size], labels [n, 3], header) of one ``scoutflow collect`` data set."""
    import numpy as np

    if not os.path.exists(prefix + ".bin") and not os.path.exists(prefix + ".json"):
        raise _no_dataset(prefix)
    try:
        with open(prefix + ".json", encoding="utf-8") as f:
            header = json.load(f)
    except OSError as e:
        raise ImitateError(f"{prefix}.json: cannot read the data set header: {e.strerror}") from e
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ImitateError(f"{prefix}.json: not valid JSON: {e}") from e
    if not isinstance(header, dict):
        raise ImitateError(f"{prefix}.json: the data set header is not a JSON object")
    for key in ("rows", "obs_len", "action_len", "episodes", "sigma", "expert", "seed", "command"):
        if key not in header:
            raise ImitateError(f"{prefix}.json: the data set header lacks `{key}`")
    for key in ("rows", "obs_len", "action_len"):
        if not _is_int(header[key]) or header[key] < 0:
            raise ImitateError(f"{prefix}.json: `{key}` = {header[key]!r} is not a count")
    if header["obs_len"] != obs_size or header["action_len"] != ACTION_SIZE:
        raise ImitateError(
            f"{prefix}.json: rows of {header['obs_len']} + {header['action_len']} values, "
            f"expected {obs_size} + {ACTION_SIZE}"
        )
    width = obs_size + ACTION_SIZE
    if not os.path.exists(prefix + ".bin"):
        raise _no_dataset(prefix)
    try:
        rows = np.fromfile(prefix + ".bin", dtype="<f4")
    except OSError as e:
        raise ImitateError(f"{prefix}.bin: cannot read the data set: {e.strerror}") from e
    if rows.size != header["rows"] * width:
        raise ImitateError(
            f"{prefix}.bin has {rows.size} values, header says {header['rows']} rows of {width}"
        )
    rows = rows.reshape(-1, width)
    return rows[:, :obs_size].copy(), rows[:, obs_size:].copy(), header


def ray_periods(cfg: Dict[str, Any]) -> List[float]:
    """``[policy] ray_period_m`` (one length or a list) as a list of lengths; ``[]`` when
    absent. A value that is not a positive length is an ``ImitateError`` naming it."""
    period = cfg.get("policy", {}).get("ray_period_m")
    if period is None:
        return []
    periods = period if isinstance(period, list) else [period]
    if any(isinstance(p, bool) for p in periods):
        raise ImitateError(f"[policy] ray_period_m = {periods!r}: not lengths")
    try:
        out = [float(p) for p in periods]
    except (TypeError, ValueError) as e:
        raise ImitateError(f"[policy] ray_period_m = {periods!r}: not lengths") from e
    if not out or not all(p > 0 and math.isfinite(p) for p in out):
        raise ImitateError(f"[policy] ray_period_m = {periods!r}: must be positive lengths")
    return out


# ---------------------------------------------------------------------------------------------
# The net and its training


def build_model(mean, std, hidden: List[int], obs_size: int = OBS_SIZE, bearing: bool = False,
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
            # ObsNormalizer: (obs - mean) / sqrt(var + eps), clipped; eps 0 and var = std^2.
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
    """Fits the MLP; returns (module, loss rows, steps, hyperparameters). With ``init`` (an
    earlier policy file of the same config) the net starts from its weights and keeps its
    normalisation: a DAgger round's fine-tuning. ``[train] reduction`` (module docstring)
    selects the loss's reduction."""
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
    reduction = str(t.get("reduction", REDUCTIONS[0]))
    if reduction not in REDUCTIONS:
        raise ImitateError(f"[train] reduction = {reduction!r}: one of {', '.join(REDUCTIONS)}")
    if reduction == "elements" and hz_w != 0.0:
        raise ImitateError(f'[train] hazard_weight = {hz_w}: the reduction "elements" has no '
                           'row weights (use reduction = "weighted-rows")')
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
    d_min = obs[:, :HAZARD_RAYS].min(axis=1)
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
            if reduction == "elements":
                loss = torch.mean((model.raw(x[idx]) - y[idx]) ** 2)
                seen = loss.item()
            else:
                err = ((model.raw(x[idx]) - y[idx]) ** 2).mean(dim=1)
                loss = torch.mean(err * w[idx])
                seen = float(err.detach().mean())
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            steps += 1
            total += seen * len(idx)
            count += len(idx)
        model.eval()
        with torch.no_grad():
            pred = torch.clamp(model.raw(x[val_idx]), -1.0, 1.0)
            val = float(torch.mean((pred - y[val_idx]) ** 2)) if n_val else float("nan")
        rows.append({"epoch": epoch, "train_mse": total / max(count, 1), "val_mse": val})
        log(f"epoch {epoch}/{epochs}: train mse {total / max(count, 1):.5f}, val mse {val:.5f} "
            f"(normalised {'target' if target else 'action'} units), "
            f"{time.perf_counter() - t0:.1f} s")
    hyper = {"hidden": hidden, "epochs": epochs, "batch_size": batch, "learning_rate": lr,
             "lr_schedule": "cosine", "val_fraction": val_frac, "activation": "tanh",
             "loss": f"mse on {'target / 0.5' if target else 'action / 0.25'}",
             "reduction": reduction, "hazard_weight": hz_w, "hazard_scale_m": hz_s,
             "bearing_sin_cos": bearing,
             **({"ray_period_m": period} if period else {}),
             "label": "target" if target else "action",
             **({"step_gain": step_gain} if target else {}),
             **({"init": init} if init else {})}
    return model.eval(), rows, steps, hyper


# ---------------------------------------------------------------------------------------------
# Outputs beside the policy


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
    render_chart(png, f"{name}: imitation loss", "epoch", "MSE (normalised label)",
                 [("train", xs, [r["train_mse"] for r in rows]),
                  ("validation", xs, [r["val_mse"] for r in rows])])
    return written + [png]


def _finite_or_none(v: float) -> Optional[float]:
    return None if math.isnan(v) else v


def write_summary(path: str, *, name: str, onnx_path: str, sidecar_path: str, rows: int,
                  loss_rows: List[Dict[str, Any]], wall_s: float) -> None:
    """The ``--summary`` JSON: what a caller needs to draw a learning curve across rounds."""
    doc = {
        "name": name,
        "onnx": onnx_path,
        "sidecar": sidecar_path,
        "rows": int(rows),
        "epochs": len(loss_rows),
        "final_train_mse": loss_rows[-1]["train_mse"] if loss_rows else None,
        "final_val_mse": _finite_or_none(loss_rows[-1]["val_mse"]) if loss_rows else None,
        "wall_time_s": round(wall_s, 3),
        "loss": [{"epoch": r["epoch"], "train_mse": r["train_mse"],
                  "val_mse": _finite_or_none(r["val_mse"])} for r in loss_rows],
    }
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")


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
    """``write_weights`` from an exported MLP graph's initializers (``STEP_GAIN`` given: the
    graph is a target-label one)."""
    import onnx
    from onnx import numpy_helper

    from .export import ACTION_SCALE

    try:
        init = {i.name: numpy_helper.to_array(i) for i in onnx.load(onnx_path).graph.initializer}
    except Exception as e:  # noqa: BLE001 - onnx raises several kinds for a bad file
        print(f"error: {onnx_path}: not a readable ONNX file: {e}", file=sys.stderr)
        return 2
    idx = sorted(int(k.split(".")[1]) for k in init
                 if k.startswith("net.") and k.endswith(".weight") and k.split(".")[1].isdigit())
    if not idx or "normalizer.mean" not in init or "normalizer.inv_std" not in init:
        print(f"error: {onnx_path}: not an MLP imitation policy (no normalizer / net.K.weight "
              "initializers)", file=sys.stderr)
        return 2
    doc = {"mean": init["normalizer.mean"].tolist(),
           "std": (1.0 / init["normalizer.inv_std"]).tolist(), "clip": 10.0,
           "layers": [(init[f"net.{i}.weight"].tolist(), init[f"net.{i}.bias"].tolist())
                      for i in idx],
           "target": step_gain is not None, "target_scale": TARGET_SCALE,
           "action_scale": ACTION_SCALE, "step_gain": step_gain or 1.0}
    try:
        with open(out, "w", encoding="utf-8") as f:
            json.dump(doc, f)
    except OSError as e:
        print(f"error: {out}: cannot write: {e.strerror}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


def _read_json(path: str, what: str) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except OSError as e:
        raise ImitateError(f"{path}: cannot read the {what}: {e.strerror}") from e
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ImitateError(f"{path}: the {what} is not valid JSON: {e}") from e


def attach(sidecar_path: str, evaluation_path: str) -> int:
    """Sets ``training.closed_loop_check`` of a sidecar to the figures of a Rust evaluation."""
    from . import sidecar

    try:
        doc = _read_json(sidecar_path, "sidecar")
        evaluation = _read_json(evaluation_path, "evaluation")
    except ImitateError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not isinstance(doc, dict) or not isinstance(doc.get("training"), dict):
        print(f"error: {sidecar_path}: no `training` object", file=sys.stderr)
        return 2
    doc["training"]["closed_loop_check"] = evaluation
    sidecar.write_sidecar(sidecar_path, doc)
    print(f"attached {evaluation_path} to {sidecar_path}")
    return 0


# ---------------------------------------------------------------------------------------------
# Command line


def parse_args(argv: Optional[List[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Imitation (DART / DAgger) trainer for search and transit policies: fits "
                    "a policy to `scoutflow collect` data sets and writes NAME.onnx, its sidecar "
                    "and the loss curve.",
        epilog=f"also: {PROG} attach SIDECAR.json EVAL.json; "
               f"{PROG} weights POLICY.onnx OUT.json [STEP_GAIN]")
    p.add_argument("config", help="policies/configs/NAME.toml")
    p.add_argument("--dataset", action="append", metavar="PREFIX",
                   help="a data set prefix (PREFIX.bin / PREFIX.json); repeat for more, in "
                        "order (default: the config's [dataset] prefix and extra)")
    p.add_argument("--out-dir", help="where NAME.onnx/.json go (default: policies; smoke "
                                     "configs: a temporary folder)")
    p.add_argument("--epochs", type=int, help="override [train] epochs")
    p.add_argument("--learning-rate", type=float, help="override [train] learning_rate")
    p.add_argument("--init", help="start from the weights (and, for an MLP, the "
                   "normalisation) of this policy file of the same config (NAME.onnx of an "
                   "earlier run; a DAgger round's fine-tuning), not from a random net")
    p.add_argument("--weights", help="also write the MLP as JSON here (for the Rust learner "
                                     "of `scoutflow collect dagger`)")
    p.add_argument("--evaluation",
                   help="a JSON file of Rust evaluation figures for the sidecar's "
                        "training.closed_loop_check")
    p.add_argument("--algorithm", choices=ALGORITHMS, default="dart",
                   help="recorded as the sidecar's training.algorithm (default: dart)")
    p.add_argument("--command", help="recorded as the sidecar's training.command (default: "
                                     "this command line)")
    p.add_argument("--summary", metavar="OUT.json",
                   help="also write a JSON summary (files, rows, loss per epoch) here")
    return p.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    """Trains, exports and writes the sidecar and loss curve (or ``attach SIDECAR EVAL``,
    ``weights POLICY OUT [STEP_GAIN]``); 2 and an ``error:`` line on a bad input."""
    raw = sys.argv[1:] if argv is None else list(argv)
    if raw[:1] == ["weights"]:
        if len(raw) not in (3, 4):
            print(f"usage: {PROG} weights POLICY.onnx OUT.json [STEP_GAIN]", file=sys.stderr)
            return 2
        gain = None
        if len(raw) == 4:
            try:
                gain = float(raw[3])
            except ValueError:
                print(f"error: STEP_GAIN {raw[3]!r} is not a number", file=sys.stderr)
                return 2
        return weights_from_onnx(raw[1], raw[2], gain)
    if raw[:1] == ["attach"]:
        if len(raw) != 3:
            print(f"usage: {PROG} attach SIDECAR.json EVAL.json", file=sys.stderr)
            return 2
        return attach(raw[1], raw[2])
    args = parse_args(raw)
    try:
        return run(args, raw)
    except ImitateError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # e.g. seeds outside the tuning block
        print(f"error: {args.config}: {e}", file=sys.stderr)
        return 2


def run(args: argparse.Namespace, raw: List[str]) -> int:
    """Reads the config and the data sets, trains, exports and writes the sidecar, the loss
    curve and (``--summary``) the summary. Nothing is written before training succeeds."""
    import numpy as np
    import torch

    from . import export, sidecar
    from .seeds import check_tuning_seeds

    cfg = load_config(args.config, dataset_required=not args.dataset)
    kind = cfg.get("kind", "search")
    obs_size = OBS_SIZES[kind]
    name = cfg.get("name", os.path.splitext(os.path.basename(args.config))[0])
    seed = int(cfg.get("seed", 0))
    check_tuning_seeds(f"imitate {name}", seed, 1000 * 64 + 2)
    t_cfg = cfg.setdefault("train", {})
    if args.epochs is not None:
        if args.epochs < 1:
            raise ImitateError(f"--epochs {args.epochs}: must be >= 1")
        t_cfg["epochs"] = args.epochs
    if args.learning_rate is not None:
        if not (math.isfinite(args.learning_rate) and args.learning_rate > 0):
            raise ImitateError(f"--learning-rate {args.learning_rate}: must be a positive number")
        t_cfg["learning_rate"] = args.learning_rate
    if args.init and not os.path.isfile(args.init):
        raise ImitateError(f"--init {args.init}: no such file")
    evaluation = _read_json(args.evaluation, "evaluation") if args.evaluation else None
    torch.set_num_threads(int(t_cfg.get("torch_threads", 1)))
    if args.dataset:
        prefixes = list(args.dataset)
    else:
        prefixes = [cfg["dataset"]["prefix"]] + list(cfg["dataset"].get("extra", []))
    parts = [load_rows(p, obs_size) for p in prefixes]
    obs = np.concatenate([p[0] for p in parts])
    act = np.concatenate([p[1] for p in parts])
    headers = [p[2] for p in parts]
    if len(obs) < 2:
        raise ImitateError(f"{', '.join(prefixes)}: {len(obs)} rows, too few to train on")
    print(f"{len(obs)} rows from {prefixes}", flush=True)
    bearing = kind == "transit"
    formats = {h.get("format", ACTION_FORMAT) for h in headers}
    if len(formats) != 1:
        raise ImitateError(f"{prefixes}: data sets of different label formats {sorted(formats)}")
    if not formats <= {ACTION_FORMAT, TARGET_FORMAT}:
        raise ImitateError(f"{prefixes}: unknown data set format {sorted(formats)} (expected "
                           f"{ACTION_FORMAT} or {TARGET_FORMAT})")
    target = formats == {TARGET_FORMAT}
    recurrent = "memory" in cfg.get("policy", {})
    if recurrent:
        from . import memory
    log = lambda m: print(m, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    try:
        if recurrent:
            if kind != "search" or not target:
                raise ImitateError("[policy] memory needs a search data set with target labels")
            if t_cfg.get("reduction", REDUCTIONS[0]) != REDUCTIONS[0]:
                raise ImitateError(f"[train] reduction = {t_cfg['reduction']!r} is for "
                                   "memoryless MLPs; [policy] memory has its own loss")
            lengths = []
            for p, h in zip(prefixes, headers):
                if not h.get("episode_rows"):
                    raise ImitateError(f"{p}.json: no `episode_rows` (collect it again: a "
                                       "policy with memory learns from whole episodes)")
                lengths += [int(k) for k in h["episode_rows"]]
            model, rows, steps, hyper = memory.train_recurrent(
                cfg, obs, act, lengths, obs_size, seed, log, init=args.init)
        else:
            model, rows, steps, hyper = train(cfg, obs, act, obs_size, bearing, seed, log,
                                              target, init=args.init)
    except ImitateError as e:
        raise ImitateError(f"{args.config}: {e}") from e
    wall_s = time.perf_counter() - t0
    out_dir = args.out_dir
    if out_dir is None:
        out_dir = tempfile.mkdtemp(prefix="scoutflow-smoke-") if cfg["smoke"] else "policies"
    os.makedirs(out_dir, exist_ok=True)
    onnx_path = os.path.join(out_dir, f"{name}.onnx")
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
    env_kwargs = dict(cfg.get("env", {}))
    command = args.command if args.command is not None else (
        f"{PROG} " + " ".join(shlex.quote(a) for a in raw))
    training = {
        "vehicle_model": env_kwargs.get("model", "iris"),
        "environment": {"kind": kind, **env_kwargs},
        "algorithm": args.algorithm,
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
        # No held-out rows (a tiny data set): NaN, which JSON cannot hold, becomes null.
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
    json_path = os.path.join(out_dir, f"{name}.json")
    sidecar.write_sidecar(json_path, doc)
    written = write_curve(rows, name, os.path.join(out_dir, "training"))
    if args.summary:
        write_summary(args.summary, name=name, onnx_path=onnx_path, sidecar_path=json_path,
                      rows=len(obs), loss_rows=rows, wall_s=wall_s)
        written.append(args.summary)
    print(f"trained in {wall_s:.1f} s; wrote {onnx_path} {json_path} " + " ".join(written),
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
