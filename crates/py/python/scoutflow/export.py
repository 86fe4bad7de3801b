"""ONNX export of a trained SB3 / sb3-contrib policy's deterministic actor (SPEC.md "Policies").

The graph takes ``obs`` [batch, n] float32 raw (any observation normalisation the trainer used is
folded into the graph) and gives
- local policies (Box action space [-1, 1]^3): ``action`` = clip(actor mean, -1, 1) x 0.25,
  already in the Rust env's action range [-0.25, 0.25];
- global policies (Discrete): ``logits`` [batch, n_rooms], the categorical distribution's logits
  (masking, where used, is applied by the caller).

The TorchScript exporter (``dynamo=False``), opset 17, with a dynamic batch axis: it gives a small
Gemm/Tanh/Clip graph (FACTS.md "Training"). ``verify_onnx`` runs onnxruntime against torch.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import torch
from torch import nn

#: Local action scale: the policy acts in [-1, 1], the Rust env takes [-0.25, 0.25] (SPEC.md).
ACTION_SCALE = 0.25

#: Largest accepted |onnxruntime - torch| on the verification batch.
MAX_ABS_DIFF = 1e-5

OPSET = 17


class ObsNormalizer(nn.Module):
    """SB3 VecNormalize's observation transform: (obs - mean) / sqrt(var + eps), clipped."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, eps: float, clip: float) -> None:
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer(
            "inv_std", torch.as_tensor(1.0 / np.sqrt(var + eps), dtype=torch.float32)
        )
        self.clip = float(clip)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # noqa: D102
        return torch.clamp((obs - self.mean) * self.inv_std, -self.clip, self.clip)


class DeterministicActor(nn.Module):
    """The exported graph: [normalise] -> features -> policy MLP -> action head [-> clip, scale]."""

    def __init__(self, policy, discrete: bool, normalizer: Optional[ObsNormalizer]) -> None:
        super().__init__()
        self.normalizer = normalizer
        self.features = policy.pi_features_extractor
        self.mlp = policy.mlp_extractor.policy_net
        self.head = policy.action_net
        self.discrete = discrete

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # noqa: D102
        x = obs if self.normalizer is None else self.normalizer(obs)
        out = self.head(self.mlp(self.features(x)))
        if self.discrete:
            return out
        return torch.clamp(out, -1.0, 1.0) * ACTION_SCALE


def actor_module(policy, discrete: bool, vec_normalize=None) -> DeterministicActor:
    """The deterministic actor of an SB3 ``ActorCriticPolicy`` as a float32 CPU module."""
    normalizer = None
    if vec_normalize is not None and getattr(vec_normalize, "norm_obs", False):
        rms = vec_normalize.obs_rms
        normalizer = ObsNormalizer(rms.mean, rms.var, vec_normalize.epsilon, vec_normalize.clip_obs)
    module = DeterministicActor(policy, discrete, normalizer)
    return module.to("cpu").float().eval()


def export_onnx(module: nn.Module, obs_size: int, path: str, discrete: bool) -> None:
    """Writes ``module`` as ONNX (TorchScript exporter, opset 17, dynamic batch) to ``path``."""
    out_name = "logits" if discrete else "action"
    dummy = torch.zeros(1, obs_size, dtype=torch.float32)
    with torch.no_grad():
        torch.onnx.export(
            module,
            (dummy,),
            path,
            input_names=["obs"],
            output_names=[out_name],
            dynamic_axes={"obs": {0: "batch"}, out_name: {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )


def verify_onnx(
    module: nn.Module, path: str, obs_low: np.ndarray, obs_high: np.ndarray, seed: int = 0
) -> Tuple[float, int]:
    """Checks the ONNX file with ``onnx.checker`` and runs onnxruntime against torch.

    The batch: 64 observations drawn uniformly within the observation space's finite bounds (plus
    a batch of one, to exercise the dynamic axis). Returns (max abs diff, batch size); raises
    ``RuntimeError`` when the difference exceeds ``MAX_ABS_DIFF``.
    """
    import onnx
    import onnxruntime as ort

    onnx.checker.check_model(onnx.load(path))
    low = np.where(np.isfinite(obs_low), obs_low, -10.0).astype(np.float32)
    high = np.where(np.isfinite(obs_high), obs_high, 10.0).astype(np.float32)
    rng = np.random.default_rng(seed)
    batch = rng.uniform(low, high, size=(64, low.shape[0])).astype(np.float32)
    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    worst = 0.0
    for obs in (batch, batch[:1]):
        (got,) = sess.run(None, {"obs": obs})
        with torch.no_grad():
            want = module(torch.from_numpy(obs)).numpy()
        if got.shape != want.shape:
            raise RuntimeError(f"{path}: onnxruntime gives shape {got.shape}, torch {want.shape}")
        worst = max(worst, float(np.max(np.abs(got - want))))
    if worst > MAX_ABS_DIFF:
        raise RuntimeError(
            f"{path}: onnxruntime and torch differ by {worst:.3g} (> {MAX_ABS_DIFF:g})"
        )
    return worst, batch.shape[0]
