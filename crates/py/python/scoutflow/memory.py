"""Recurrent (memory-carrying) imitation policies for ``scoutflow.imitate``: ``[policy] memory``.

A memoryless policy sees only the 47 observation values of SPEC.md. The lane search it imitates
keeps state the observation lacks: which wall its lanes began at, which lane it flies, how far it
has stepped (docs/imitation.md, "a small camera"). A POMDP policy may keep a belief of its own;
this one keeps a GRU state.

The net (per step): normalisation and the periodic ray features of ``imitate`` -> ``e = tanh(W x)``
-> GRU cell ``h' = GRU(e, h)`` -> ``tanh`` MLP on ``[e, h']`` -> target velocity -> action as in
``imitate``'s target mode. The exported ONNX graph has two inputs, ``obs`` [batch, 47] and
``state`` [batch, m], and two outputs, ``action`` [batch, 3] and ``state_out`` [batch, m]; the
sidecar says so in ``"state"`` (docs/policy-format.md, "Recurrent policies"). The state is zero
when the vehicle enters a room. The GRU cell is written out with MatMul / Sigmoid / Tanh in the
graph (no ONNX ``GRU`` operator), so tract and onnxruntime run the same plain operators.

Training: truncated back-propagation through time over whole episodes (the data set header's
``episode_rows``), ``chunk`` steps at a time, ``batch_episodes`` episodes side by side, the state
carried (detached) from one chunk to the next; the loss is ``imitate``'s weighted MSE on the
label.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from .imitate import ImitateError
from .imitate import ray_periods

HAZARD_RAYS = 36
ACTION_SIZE = 3
TARGET_SCALE = 0.5


#: ``[policy] memory_sees``: what the GRU reads. ``"all"``: the encoded observation;
#: ``"rays-and-sectors"``: its own encoding of the hazard rays, their features and the sector
#: distances, without the measured velocities (which tell a net what the last command was).
MEMORY_SEES = ("all", "rays-and-sectors")


def build_recurrent_model(mean, std, obs_size: int, periods: List[float], encoder: int,
                          memory: int, head: List[int], step_gain: float,
                          memory_sees: str = "all"):
    """The recurrent imitator (module docstring). ``forward(obs, state) -> (action, state_out)``
    is the exported step; ``sequence(obs [B, T, n], h [1, B, m])`` the training form."""
    import torch
    from torch import nn

    from .export import ACTION_SCALE, ObsNormalizer

    class RecurrentImitator(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.normalizer = ObsNormalizer(mean, std**2, 0.0, 10.0)
            self.periods = list(periods)
            width = obs_size + 2 * HAZARD_RAYS * len(self.periods)
            self.encoder = nn.Linear(width, encoder)
            self.blind = memory_sees == "rays-and-sectors"
            if self.blind:
                self.memory_encoder = nn.Linear(width - 3, encoder)
            self.gru = nn.GRU(encoder, memory, batch_first=True)
            layers: List[nn.Module] = []
            w = encoder + memory
            for h in head:
                layers += [nn.Linear(w, h), nn.Tanh()]
                w = h
            layers.append(nn.Linear(w, ACTION_SIZE))
            self.head = nn.Sequential(*layers)
            self.memory = memory
            self.step_gain = step_gain

        def encode(self, obs: torch.Tensor):
            """(the head's encoding, the GRU's input)."""
            x = self.normalizer(obs)
            feats = []
            for period in self.periods:
                phase = obs[..., :HAZARD_RAYS] * (2.0 * math.pi / period)
                feats += [torch.sin(phase), torch.cos(phase)]
            e = torch.tanh(self.encoder(torch.cat([x] + feats, dim=-1)))
            if not self.blind:
                return e, e
            seen = torch.cat([x[..., : obs_size - 3]] + feats, dim=-1)
            return e, torch.tanh(self.memory_encoder(seen))

        def sequence(self, obs: torch.Tensor, h: torch.Tensor):
            """Raw outputs [B, T, 3] (the label's units, before the clip) and the last state."""
            e, em = self.encode(obs)
            out, h_last = self.gru(em, h)
            return self.head(torch.cat([e, out], dim=-1)), h_last

        def cell(self, e: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
            """One GRU step with nn.GRU's weights and equations, in plain operators."""
            gi = torch.nn.functional.linear(e, self.gru.weight_ih_l0, self.gru.bias_ih_l0)
            gh = torch.nn.functional.linear(h, self.gru.weight_hh_l0, self.gru.bias_hh_l0)
            m = self.memory
            r = torch.sigmoid(gi[:, :m] + gh[:, :m])
            z = torch.sigmoid(gi[:, m : 2 * m] + gh[:, m : 2 * m])
            n = torch.tanh(gi[:, 2 * m :] + r * gh[:, 2 * m :])
            return (1.0 - z) * n + z * h

        def forward(self, obs: torch.Tensor, state: torch.Tensor):  # noqa: D102
            e, em = self.encode(obs)
            h = self.cell(em, state)
            raw = self.head(torch.cat([e, h], dim=-1))
            goal = torch.clamp(raw, -1.0, 1.0) * TARGET_SCALE
            step = self.step_gain * (goal - obs[:, obs_size - 3 : obs_size])
            return torch.clamp(step, -ACTION_SCALE, ACTION_SCALE), h

    return RecurrentImitator()


def split_episodes(obs: np.ndarray, act: np.ndarray, lengths: List[int]):
    """Padded episodes: obs [N, L, n], labels [N, L, 3], mask [N, L] (1 on real rows)."""
    if sum(lengths) != len(obs) or any(n <= 0 for n in lengths):
        raise ImitateError(
            f"episode_rows sum to {sum(lengths)} (or hold a zero), the data has {len(obs)} rows")
    n, longest = len(lengths), max(lengths)
    xo = np.zeros((n, longest, obs.shape[1]), np.float32)
    xa = np.zeros((n, longest, act.shape[1]), np.float32)
    mask = np.zeros((n, longest), np.float32)
    start = 0
    for i, k in enumerate(lengths):
        xo[i, :k] = obs[start : start + k]
        xa[i, :k] = act[start : start + k]
        mask[i, :k] = 1.0
        if k < longest:  # repeat the last row: the padding is masked, but stays in range
            xo[i, k:] = obs[start + k - 1]
        start += k
    return xo, xa, mask


def train_recurrent(cfg: Dict[str, Any], obs: np.ndarray, act: np.ndarray, lengths: List[int],
                    obs_size: int, seed: int, log: Callable[[str], None],
                    init: Optional[str] = None):
    """Fits the recurrent imitator (from the torch weights at ``init``, normalisation
    included, where given); returns (module, loss rows, steps, hyperparameters)."""
    import torch

    pol = cfg.get("policy", {})
    t = cfg.get("train", {})
    memory = int(pol.get("memory", 0))
    encoder = int(pol.get("encoder", 128))
    head = [int(h) for h in pol.get("hidden", [256])]
    if memory < 1 or encoder < 1 or not head or min(head) < 1:
        raise ImitateError(f"[policy] memory = {memory}, encoder = {encoder}, hidden = {head}: "
                           "must be positive sizes")
    periods = ray_periods(cfg)
    sees = str(pol.get("memory_sees", "all"))
    if sees not in MEMORY_SEES:
        raise ImitateError(f"[policy] memory_sees = {sees!r}: one of {', '.join(MEMORY_SEES)}")
    epochs = int(t.get("epochs", 20))
    chunk = int(t.get("chunk", 100))
    batch_eps = int(t.get("batch_episodes", 32))
    lr = float(t.get("learning_rate", 2e-3))
    val_frac = float(t.get("val_fraction", 0.05))
    hz_w = float(t.get("hazard_weight", 0.0))
    hz_s = float(t.get("hazard_scale_m", 0.3))
    step_gain = float(t.get("step_gain", 1.0))
    clip_norm = float(t.get("grad_clip", 1.0))
    if chunk < 1 or batch_eps < 1:
        raise ImitateError(f"[train] chunk = {chunk}, batch_episodes = {batch_eps}: must be >= 1")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean = obs.mean(axis=0)
    std = np.maximum(obs.std(axis=0), 1e-3)
    model = build_recurrent_model(mean, std, obs_size, periods, encoder, memory, head, step_gain,
                                  sees)
    if init:
        model.load_state_dict(weights_of_onnx(init, model.state_dict()))
    xo, xa, mask = split_episodes(obs, act, lengths)
    y = np.clip(xa / TARGET_SCALE, -1.0, 1.0).astype(np.float32)
    d_min = xo[:, :, :HAZARD_RAYS].min(axis=2)
    w = (1.0 + hz_w * np.exp(-d_min / max(hz_s, 1e-6))) * mask
    w = (w / (w.sum() / mask.sum())).astype(np.float32)
    xo_t, y_t, w_t, m_t = (torch.from_numpy(a) for a in (xo, y, w, mask))
    perm = rng.permutation(len(lengths))
    n_val = max(1, int(len(lengths) * val_frac)) if val_frac > 0 else 0
    val_eps, tr_eps = perm[:n_val], perm[n_val:]
    longest = xo.shape[1]
    chunks_per_batch = (longest + chunk - 1) // chunk
    steps_per_epoch = ((len(tr_eps) + batch_eps - 1) // batch_eps) * chunks_per_batch
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch)

    def run(eps: np.ndarray, train: bool) -> float:
        total, count = 0.0, 0.0
        for s in range(0, len(eps), batch_eps):
            idx = torch.from_numpy(np.sort(eps[s : s + batch_eps]))
            h = torch.zeros(1, len(idx), memory)
            for c in range(0, longest, chunk):
                m = m_t[idx, c : c + chunk]
                if float(m.sum()) == 0.0:
                    break
                with torch.set_grad_enabled(train):
                    raw, h = model.sequence(xo_t[idx, c : c + chunk], h)
                    if not train:
                        raw = torch.clamp(raw, -1.0, 1.0)
                    err = ((raw - y_t[idx, c : c + chunk]) ** 2).mean(dim=2)
                    if train:
                        loss = (err * w_t[idx, c : c + chunk]).sum() / m.sum()
                        opt.zero_grad()
                        loss.backward()
                        torch.nn.utils.clip_grad_norm_(model.parameters(), clip_norm)
                        opt.step()
                        sched.step()
                h = h.detach()
                total += float((err.detach() * m).sum())
                count += float(m.sum())
        return total / max(count, 1.0)

    rows, steps = [], 0
    for epoch in range(1, epochs + 1):
        t0 = time.perf_counter()
        model.train()
        train_mse = run(rng.permutation(tr_eps), True)
        steps += steps_per_epoch
        model.eval()
        val = run(val_eps, False) if n_val else float("nan")
        rows.append({"epoch": epoch, "train_mse": train_mse, "val_mse": val})
        log(f"epoch {epoch}/{epochs}: train mse {train_mse:.5f}, val mse {val:.5f} "
            f"(normalised target units), {time.perf_counter() - t0:.1f} s")
    hyper = {"memory": memory, "memory_sees": sees, "encoder": encoder, "hidden": head,
             "cell": "gru",
             "epochs": epochs, "chunk": chunk, "batch_episodes": batch_eps,
             "learning_rate": lr, "lr_schedule": "cosine", "grad_clip": clip_norm,
             "val_fraction": val_frac, "activation": "tanh",
             "loss": "mse on target / 0.5, truncated BPTT over episodes",
             "hazard_weight": hz_w, "hazard_scale_m": hz_s,
             **({"ray_period_m": periods} if periods else {}),
             "label": "target", "step_gain": step_gain,
             "samples_seen": int(mask[tr_eps].sum()) * epochs,
             **({"init": init} if init else {})}
    return model.eval(), rows, steps, hyper


def weights_of_onnx(path: str, like: Dict[str, Any]) -> Dict[str, Any]:
    """The torch weights of a recurrent policy written by ``export_recurrent`` (its graph's
    initializers keep the module's names), shaped like ``like``; a clear error where the file
    is not such a policy or its sizes differ from the config's."""
    import onnx
    import torch
    from onnx import numpy_helper

    try:
        init = {i.name: numpy_helper.to_array(i) for i in onnx.load(path).graph.initializer}
    except Exception as e:  # noqa: BLE001 - onnx raises several kinds for a bad file
        raise ImitateError(f"--init {path}: not an ONNX file: {e}") from e
    out = {}
    for name, want in like.items():
        if name not in init:
            raise ImitateError(f"--init {path}: no `{name}`; not an imitate policy of "
                               "this config's kind (recurrent or not)")
        if tuple(init[name].shape) != tuple(want.shape):
            raise ImitateError(f"--init {path}: `{name}` is {tuple(init[name].shape)}, the "
                               f"config's net has {tuple(want.shape)}")
        out[name] = torch.from_numpy(init[name].copy())
    return out


def export_recurrent(model, obs_size: int, path: str) -> None:
    """Writes the one-step graph: inputs ``obs``, ``state``; outputs ``action``, ``state_out``."""
    import torch

    from .export import OPSET

    obs = torch.zeros(1, obs_size, dtype=torch.float32)
    state = torch.zeros(1, model.memory, dtype=torch.float32)
    with torch.no_grad():
        torch.onnx.export(
            model, (obs, state), path,
            input_names=["obs", "state"], output_names=["action", "state_out"],
            dynamic_axes={k: {0: "batch"} for k in ("obs", "state", "action", "state_out")},
            opset_version=OPSET, dynamo=False,
        )


def verify_recurrent(model, path: str, obs_low: np.ndarray, obs_high: np.ndarray,
                     seed: int = 0, steps: int = 20) -> Tuple[float, int]:
    """onnxruntime against torch over ``steps`` steps of a batch of 64 random observations,
    each step's state fed back (so the state path is checked, not only a zero state); also the
    exported cell against ``sequence`` (nn.GRU). Returns (max abs diff, batch); raises
    ``RuntimeError`` over ``MAX_ABS_DIFF``."""
    import onnx
    import onnxruntime as ort
    import torch

    from .export import MAX_ABS_DIFF

    onnx.checker.check_model(onnx.load(path))
    low = np.where(np.isfinite(obs_low), obs_low, -10.0).astype(np.float32)
    high = np.where(np.isfinite(obs_high), obs_high, 10.0).astype(np.float32)
    rng = np.random.default_rng(seed)
    batch = 64
    seq = rng.uniform(low, high, size=(steps, batch, low.shape[0])).astype(np.float32)
    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    worst = 0.0
    h_ort = np.zeros((batch, model.memory), np.float32)
    h_pt = torch.zeros(batch, model.memory)
    with torch.no_grad():
        for k in range(steps):
            got_a, h_ort = sess.run(None, {"obs": seq[k], "state": h_ort})
            want_a, h_pt = model(torch.from_numpy(seq[k]), h_pt)
            worst = max(worst, float(np.max(np.abs(got_a - want_a.numpy()))),
                        float(np.max(np.abs(h_ort - h_pt.numpy()))))
        # The written-out cell is nn.GRU's: the last state of the sequence form agrees.
        _, h_seq = model.sequence(torch.from_numpy(seq.transpose(1, 0, 2).copy()),
                                  torch.zeros(1, batch, model.memory))
        worst = max(worst, float(torch.max(torch.abs(h_seq[0] - h_pt))))
    if worst > MAX_ABS_DIFF:
        raise RuntimeError(
            f"{path}: onnxruntime / the GRU cell and torch differ by {worst:.3g} "
            f"(> {MAX_ABS_DIFF:g})")
    return worst, batch


def state_spec(model) -> Dict[str, Any]:
    """The sidecar's ``state`` object."""
    return {"input": "state", "output": "state_out", "size": int(model.memory)}


__all__ = ["build_recurrent_model", "split_episodes", "train_recurrent",
           "export_recurrent", "verify_recurrent", "state_spec"]

