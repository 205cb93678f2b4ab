"""Behaviour cloning from an expert dataset: a numpy MLP trained on ``skel2mjcf dataset``.

    skel2mjcf dataset skel2mjcf/data/motions/synthetic_walk.npz --out walk.h5
    python examples/bc_policy.py walk.h5 [--epochs 300] [--episodes 3]

Reads every rollout of the file (layout: :mod:`skel2mjcf.dm_control.dataset`), fits a
two-hidden-layer tanh MLP from the observations (flattened, standardized) to the expert's
mean actions by mean squared error with Adam (numpy only, no deep-learning framework), then
runs the cloned policy in the ``Track`` environment of the file's first clip (its β and
gender, the file's control timestep, from the first frame) and prints its episode return
(over the maximum, 1 per control step) and length next to the expert's noisy rollouts.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import h5py
import numpy as np

from skel2mjcf.dm_control import SkelWalker, make_environment
from skel2mjcf.motion import read_motion


def _features(observations: dict, names: list[str]) -> np.ndarray:
    """The observations ``names`` (each (T, …)) flattened and concatenated (T, D)."""
    columns = [np.asarray(observations[n], dtype=np.float64) for n in names]
    return np.concatenate([c.reshape(len(c), -1) for c in columns], axis=1)


def load_pairs(path: Path) -> tuple[np.ndarray, np.ndarray, list[str], list[float]]:
    """Inputs (N, D), targets (N, nu) (the expert's mean actions), the observation names
    and the expert rollouts' normalized returns."""
    inputs, targets, returns = [], [], []
    with h5py.File(path, "r") as f:
        names = [str(n) for n in f.attrs["observation_names"]]
        for clip in f["clips"].values():
            for rollout in clip["rollouts"].values():
                observed = {n: rollout[f"observations/{n}"][:-1] for n in names}
                inputs.append(_features(observed, names))
                targets.append(rollout["mean_actions"][()])
                returns.append(float(rollout.attrs["normalized_return"]))
    return np.concatenate(inputs), np.concatenate(targets), names, returns


class Mlp:
    """``tanh(x·W1 + b1) -> tanh(·W2 + b2) -> ·W3 + b3`` on standardized inputs."""

    def __init__(self, inputs: np.ndarray, outputs: int, hidden: int, rng) -> None:
        self.mean, self.scale = inputs.mean(axis=0), inputs.std(axis=0) + 1e-6
        sizes = [inputs.shape[1], hidden, hidden, outputs]
        self.params = []
        for a, b in itertools.pairwise(sizes):
            self.params += [rng.normal(0.0, 1.0 / np.sqrt(a), (a, b)), np.zeros(b)]

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """The outputs (N, nu) and each layer's input (for the backward pass)."""
        h, layers = (x - self.mean) / self.scale, []
        for i in range(0, len(self.params), 2):
            layers.append(h)
            h = h @ self.params[i] + self.params[i + 1]
            if i + 2 < len(self.params):
                h = np.tanh(h)
        return h, layers

    def gradients(self, x: np.ndarray, y: np.ndarray) -> tuple[float, list[np.ndarray]]:
        """Mean squared error and its gradient with respect to every parameter."""
        out, layers = self.forward(x)
        delta = 2.0 * (out - y) / y.size
        grads: list[np.ndarray] = []
        for i in range(len(self.params) - 2, -1, -2):
            grads[:0] = [layers[i // 2].T @ delta, delta.sum(axis=0)]
            if i:
                delta = (delta @ self.params[i].T) * (1.0 - layers[i // 2] ** 2)
        return float(np.mean((out - y) ** 2)), grads

    def train(self, x, y, epochs: int, batch: int, rate: float, rng) -> float:
        """Adam (β = 0.9, 0.999) over shuffled minibatches; returns the last epoch's loss."""
        first = [np.zeros_like(p) for p in self.params]
        second = [np.zeros_like(p) for p in self.params]
        step, loss = 0, np.nan
        for epoch in range(epochs):
            order, losses = rng.permutation(len(x)), []
            for start in range(0, len(x), batch):
                rows = order[start : start + batch]
                value, grads = self.gradients(x[rows], y[rows])
                losses.append(value)
                step += 1
                for p, g, m, v in zip(self.params, grads, first, second, strict=True):
                    m[:] = 0.9 * m + 0.1 * g
                    v[:] = 0.999 * v + 0.001 * g * g
                    p -= rate * (m / (1 - 0.9**step)) / (np.sqrt(v / (1 - 0.999**step)) + 1e-8)
            loss = float(np.mean(losses))
            if epoch % 50 == 0 or epoch == epochs - 1:
                print(f"epoch {epoch + 1}/{epochs}: mean squared error {loss:.5f}", flush=True)
        return loss


def evaluate(path: Path, policy: Mlp, names: list[str], episodes: int) -> list[tuple]:
    """Return, normalized return and length of ``episodes`` episodes of ``policy`` in the
    ``Track`` environment of the file's first clip, from its first frame."""
    with h5py.File(path, "r") as f:
        clip_group = f["clips/0000"]
        source, gender = str(clip_group.attrs["source"]), str(clip_group.attrs["gender"])
        betas, dt = clip_group["betas"][()], float(f.attrs["control_timestep"])
    walker = SkelWalker(betas=betas, gender=gender or "male", skin=False, bones=False)
    env = make_environment("track", walker, read_motion(source), control_timestep=dt,
                           random_start=False, random_state=0)  # fmt: skip
    spec, results = env.action_spec(), []
    for _ in range(episodes):
        time_step, total, steps = env.reset(), 0.0, 0
        while not time_step.last():
            features = _features({n: [time_step.observation[n]] for n in names}, names)
            action = np.clip(policy.forward(features)[0][0], spec.minimum, spec.maximum)
            time_step = env.step(action)
            total, steps = total + time_step.reward, steps + 1
        maximum = env.task.reference.n_frames - 1
        results.append((total, total / maximum, steps, maximum))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path, help="file written by skel2mjcf dataset")
    parser.add_argument("--hidden", type=int, default=256, help="units per hidden layer")
    parser.add_argument("--epochs", type=int, default=300)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--rate", type=float, default=1e-3, help="Adam step size")
    parser.add_argument("--episodes", type=int, default=1, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    inputs, targets, names, expert_returns = load_pairs(args.dataset)
    print(f"{len(inputs)} (observation, mean action) pairs, {inputs.shape[1]} inputs, "
          f"{targets.shape[1]} actions")  # fmt: skip
    policy = Mlp(inputs, targets.shape[1], args.hidden, rng)
    policy.train(inputs, targets, args.epochs, args.batch, args.rate, rng)
    print("expert rollouts: normalized return "
          + ", ".join(f"{r:.3f}" for r in expert_returns))  # fmt: skip
    for total, normalized, steps, maximum in evaluate(args.dataset, policy, names, args.episodes):
        print(f"cloned policy: return {total:.1f} ({normalized:.3f} of its maximum {maximum}), "
              f"{steps}/{maximum} steps")  # fmt: skip


if __name__ == "__main__":
    main()
