"""A trained policy network run with numpy alone: no torch, no Stable-Baselines3.

:class:`MlpPolicy` holds what acting needs of a Stable-Baselines3 PPO ``MlpPolicy`` with a
discrete action space trained behind ``VecNormalize``: the observation normaliser (running
mean and variance, clip, epsilon), the policy network's layers (tanh between them) and the
action head.  :meth:`MlpPolicy.act` is the deterministic action (the most likely one), as
``model.predict(venv.normalize_obs(obs), deterministic=True)`` gives it.  The weights are a
``.npz`` file (arrays plus a JSON ``meta`` string: how they were trained);
:func:`paddysim.studies.learned_policy.export_policy` writes one from a trained model.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The activations between hidden layers.
_ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
#: Where the shipped policies live (package data).
WEIGHTS_DIR = Path(__file__).parent / "weights"


@dataclass(frozen=True)
class MlpPolicy:
    """A normaliser, hidden tanh layers and an action head.

    Attributes:
        obs_mean, obs_var: the normaliser's running mean and variance per observation row.
        clip_obs: normalised observations are clipped to +-clip_obs.
        epsilon: added to the variance before its square root.
        layers: ``(weight (out, in), bias (out,))`` of each hidden layer, input first.
        head: ``(weight (actions, in), bias (actions,))`` of the action scores (PPO's
            logits or DQN's Q-values: the action is their argmax either way).
        activation: between the layers, "tanh" (SB3's PPO default) or "relu" (DQN's).
        meta: how the weights were made (env id and keywords, training seed, steps, ...).
    """

    obs_mean: FloatArray
    obs_var: FloatArray
    clip_obs: float
    epsilon: float
    layers: tuple[tuple[FloatArray, FloatArray], ...]
    head: tuple[FloatArray, FloatArray]
    meta: dict[str, Any] = field(default_factory=dict)
    activation: str = "tanh"

    def __post_init__(self) -> None:
        n = self.obs_mean.shape
        if self.obs_var.shape != n or len(n) != 1:
            raise ValueError(
                f"obs_mean and obs_var must be (n,) arrays, got {n}, {self.obs_var.shape}"
            )
        if self.activation not in _ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(_ACTIVATIONS)}")
        width = n[0]
        for i, (w, b) in enumerate((*self.layers, self.head)):
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(f"layer {i} has weight {w.shape} and bias {b.shape} after {width}")
            width = w.shape[0]

    @property
    def n_actions(self) -> int:
        """Number of discrete actions."""
        return int(self.head[0].shape[0])

    def normalize(self, obs: FloatArray) -> FloatArray:
        """The normalised, clipped observation (as ``VecNormalize.normalize_obs``)."""
        z = (np.asarray(obs, dtype=np.float64) - self.obs_mean) / np.sqrt(
            self.obs_var + self.epsilon
        )
        return np.clip(z, -self.clip_obs, self.clip_obs)

    def logits(self, obs: FloatArray) -> FloatArray:
        """The action logits of one observation."""
        h = self.normalize(obs)
        act = _ACTIVATIONS[self.activation]
        for w, b in self.layers:
            h = act(w @ h + b)
        w, b = self.head
        return w @ h + b

    def act(self, obs: FloatArray) -> int:
        """The deterministic action: the index of the largest logit (ties: the first)."""
        return int(np.argmax(self.logits(obs)))

    def save(self, path: str | Path) -> None:
        """Write the ``.npz`` (temporary file, then rename: never half-written)."""
        path = Path(path)
        arrays: dict[str, Any] = {
            "obs_mean": self.obs_mean,
            "obs_var": self.obs_var,
            "clip_obs": np.array(self.clip_obs),
            "epsilon": np.array(self.epsilon),
            "head_w": self.head[0],
            "head_b": self.head[1],
            "meta": np.array(json.dumps(self.meta, sort_keys=True)),
            "activation": np.array(self.activation),
        }
        for i, (w, b) in enumerate(self.layers):
            arrays[f"layer{i}_w"], arrays[f"layer{i}_b"] = w, b
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".npz")
        os.close(fd)
        try:
            np.savez(tmp, **arrays)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: str | Path) -> MlpPolicy:
        """Read a ``.npz`` written by :meth:`save`; ValueError naming a missing array."""
        with np.load(Path(path), allow_pickle=False) as z:
            names = set(z.files)
            need = {"obs_mean", "obs_var", "clip_obs", "epsilon", "head_w", "head_b", "meta"}
            missing = sorted(need - names)
            if missing:
                raise ValueError(f"{path}: not a policy file (missing {', '.join(missing)})")
            n_layers = sum(1 for k in names if k.startswith("layer") and k.endswith("_w"))
            layers = tuple(
                (z[f"layer{i}_w"].astype(np.float64), z[f"layer{i}_b"].astype(np.float64))
                for i in range(n_layers)
            )
            return cls(
                obs_mean=z["obs_mean"].astype(np.float64),
                obs_var=z["obs_var"].astype(np.float64),
                clip_obs=float(z["clip_obs"]),
                epsilon=float(z["epsilon"]),
                layers=layers,
                head=(z["head_w"].astype(np.float64), z["head_b"].astype(np.float64)),
                meta=json.loads(str(z["meta"])),
                activation=str(z["activation"]) if "activation" in names else "tanh",
            )


def shipped_policy(name: str = "ridge_decision_ppo") -> MlpPolicy:
    """A policy shipped with paddysim (``envs/weights/<name>.npz``); FileNotFoundError
    naming the shipped ones otherwise."""
    path = WEIGHTS_DIR / f"{name}.npz"
    if not path.exists():
        have = sorted(p.stem for p in WEIGHTS_DIR.glob("*.npz"))
        raise FileNotFoundError(f"no shipped policy {name!r} (shipped: {have or 'none'})")
    return MlpPolicy.load(path)
