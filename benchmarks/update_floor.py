"""How fast a float32 delay-0 update can be in eager PyTorch on this CPU: GSAC's ``train`` against the
same update written out by hand, with and without autograd.

Both hand-written updates do GSAC delay 0's arithmetic (one SAC gradient step: targets from the actor's
sample at s' and the Polyak target critic, the twin critic's loss and fused-Adam step, the actor loss
through the updated critic with detached critic weights, Polyak update) on (256, 256) networks, batch
256 and Pendulum's shapes, with nothing else: no replay sampling (one fixed batch), no logging, no
temperature update, no SB3 modules. ``autograd`` builds the graph as usual; ``manual`` computes every
gradient by hand (ReLU masks, the min over the twins, the tanh-Gaussian log-probability) with no
autograd at all. ``gsac`` and ``sac`` are ``GSAC(delay=0).train`` and SB3 SAC's ``train`` on a filled
replay buffer. The four alternate in rounds; the figure per arm is the median over rounds of the
10th percentile of the process CPU time of one update (robust to other processes).

    python benchmarks/update_floor.py --rounds 5 --updates 200

Writes ``results/throughput/update_floor.csv`` and ``UPDATE_FLOOR_COMMAND.txt`` (``--out``).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import shlex
import sys
import time
from collections.abc import Callable

_here = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [path for path in sys.path if os.path.abspath(path or os.curdir) != _here]

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

BATCH, OBS, ACT, HIDDEN = 256, 3, 1, 256
GAMMA, TAU, ALPHA, EPSILON = 0.99, 0.005, 0.2, 1e-6
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


class HandWrittenUpdate:
    """GSAC delay 0's update on one fixed batch, through autograd (``autograd_step``) or by hand
    (``manual_step``); both start from the same weights and draw the same noise for a given seed."""

    def __init__(self, seed: int = 0):
        generator = th.Generator().manual_seed(seed)

        def layer(n_in: int, n_out: int, members: int | None = None) -> tuple[th.Tensor, th.Tensor]:
            bound = 1 / math.sqrt(n_in)
            shape = (n_in, n_out) if members is None else (members, n_in, n_out)
            bias_shape = (n_out,) if members is None else (members, 1, n_out)
            weight = (th.rand(shape, generator=generator) * 2 - 1) * bound
            bias = (th.rand(bias_shape, generator=generator) * 2 - 1) * bound
            return weight.requires_grad_(), bias.requires_grad_()

        # actor: obs -> 256 -> 256 -> (mean, log_std)
        # critic: 2 stacked members, (obs, act) -> 256 -> 256 -> 1
        self.actor_layers = [layer(OBS, HIDDEN), layer(HIDDEN, HIDDEN)]
        self.mean_head, self.log_std_head = layer(HIDDEN, ACT), layer(HIDDEN, ACT)
        self.critic_layers = [layer(OBS + ACT, HIDDEN, 2), layer(HIDDEN, HIDDEN, 2), layer(HIDDEN, 1, 2)]
        self.target_layers = [(w.detach().clone(), b.detach().clone()) for w, b in self.critic_layers]
        self.actor_params = [
            p for pair in [*self.actor_layers, self.mean_head, self.log_std_head] for p in pair
        ]
        self.critic_params = [p for pair in self.critic_layers for p in pair]
        self.target_params = [t for pair in self.target_layers for t in pair]
        self.actor_optimizer = th.optim.Adam(self.actor_params, lr=3e-4, fused=True)
        self.critic_optimizer = th.optim.Adam(self.critic_params, lr=3e-4, fused=True)
        self.observations = th.randn(BATCH, OBS, generator=generator)
        self.actions = th.rand(BATCH, ACT, generator=generator) * 2 - 1
        self.next_observations = th.randn(BATCH, OBS, generator=generator)
        self.rewards = th.randn(BATCH, generator=generator)
        self.dones = (th.rand(BATCH, generator=generator) < 0.01).float()

    # -- shared pieces ------------------------------------------------------------------------------
    def _actor(
        self, observations: th.Tensor, keep: list | None = None
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        hidden = observations
        for weight, bias in self.actor_layers:
            hidden = th.addmm(bias, hidden, weight).relu_()
            if keep is not None:
                keep.append(hidden)
        mean = th.addmm(self.mean_head[1], hidden, self.mean_head[0])
        raw_log_std = th.addmm(self.log_std_head[1], hidden, self.log_std_head[0])
        return mean, raw_log_std.clamp(-20, 2), raw_log_std

    @staticmethod
    def _squash(
        mean: th.Tensor, log_std: th.Tensor, noise: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        # a = tanh(mean + std * noise); log pi = sum N(.|mean, std) - sum log(1 - a^2 + eps)
        std = log_std.exp()
        gaussian = mean + noise * std
        actions = th.tanh(gaussian)
        log_prob = (-((gaussian - mean) ** 2) / (2 * std**2) - log_std - LOG_SQRT_2PI).sum(1)
        return actions, log_prob - th.log(1 - actions**2 + EPSILON).sum(1), std

    @staticmethod
    def _critic(observations, actions, layers, keep: list | None = None, detach: bool = False) -> th.Tensor:
        hidden = th.cat([observations, actions], 1).expand(2, BATCH, OBS + ACT)
        if keep is not None:
            keep.append(hidden)
        for index, (weight, bias) in enumerate(layers):
            if detach:
                weight, bias = weight.detach(), bias.detach()
            hidden = th.baddbmm(bias, hidden, weight)
            if index < len(layers) - 1:
                hidden = hidden.relu_()
            if keep is not None:
                keep.append(hidden)
        return hidden.squeeze(-1)  # (2, B)

    def _targets(self, next_noise: th.Tensor) -> th.Tensor:
        with th.no_grad():
            mean, log_std, _ = self._actor(self.next_observations)
            next_actions, next_log_prob, _ = self._squash(mean, log_std, next_noise)
            next_q = self._critic(self.next_observations, next_actions, self.target_layers).min(0).values
            # y = r + (1 - done) * gamma * (min_j Qbar_j(s', a') - alpha * log pi(a'|s'))
            return self.rewards + (1 - self.dones) * GAMMA * (next_q - ALPHA * next_log_prob)

    @th.no_grad()
    def _polyak(self) -> None:
        th._foreach_mul_(self.target_params, 1 - TAU)
        th._foreach_add_(self.target_params, self.critic_params, alpha=TAU)

    # -- the two updates ---------------------------------------------------------------------------------
    def autograd_step(self) -> tuple[float, float]:
        noise, next_noise = th.randn(BATCH, ACT), th.randn(BATCH, ACT)
        targets = self._targets(next_noise)
        q_values = self._critic(self.observations, self.actions, self.critic_layers)
        critic_loss = 0.5 * (q_values - targets).pow(2).mean(1).sum()  # 0.5 sum_j mean_b (Q_j - y)^2
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        mean, log_std, _ = self._actor(self.observations)
        actions, log_prob, _ = self._squash(mean, log_std, noise)
        q_pi = self._critic(self.observations, actions, self.critic_layers, detach=True).min(0).values
        actor_loss = (ALPHA * log_prob - q_pi).mean()  # E[alpha log pi - min_j Q_j(s, a~pi)]
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()
        self._polyak()
        return critic_loss.detach(), actor_loss.detach()

    @th.no_grad()
    def manual_step(self) -> tuple[float, float]:
        noise, next_noise = th.randn(BATCH, ACT), th.randn(BATCH, ACT)
        targets = self._targets(next_noise)
        # critic: forward keeping the activations, then d loss / d Q_j = (Q_j - y) / B back through the layers
        activations: list[th.Tensor] = []
        q_values = self._critic(self.observations, self.actions, self.critic_layers, keep=activations)
        errors = q_values - targets
        critic_loss = 0.5 * errors.pow(2).mean(1).sum()
        grad = (errors / BATCH).unsqueeze(-1)
        for index in range(len(self.critic_layers) - 1, -1, -1):
            weight, bias = self.critic_layers[index]
            weight.grad = th.bmm(activations[index].transpose(1, 2), grad)  # dW = x^T g
            bias.grad = grad.sum(1, keepdim=True)
            if index > 0:
                grad = th.bmm(grad, weight.transpose(1, 2)).mul_(activations[index] > 0)  # relu mask
        self.critic_optimizer.step()
        # actor: forward through the updated critic, then back to the actions only (critic weights detached)
        actor_hidden: list[th.Tensor] = [self.observations]
        mean, log_std, raw_log_std = self._actor(self.observations, keep=actor_hidden)
        actions, log_prob, std = self._squash(mean, log_std, noise)
        activations = []
        q_pi = self._critic(self.observations, actions, self.critic_layers, keep=activations)
        q_min = q_pi.min(0)
        actor_loss = (ALPHA * log_prob - q_min.values).mean()
        grad = th.zeros(2, BATCH, 1).scatter_(
            0, q_min.indices.view(1, BATCH, 1), -1.0 / BATCH
        )  # the min twin
        for index in range(len(self.critic_layers) - 1, -1, -1):
            grad = th.bmm(grad, self.critic_layers[index][0].transpose(1, 2))
            if index > 0:
                grad.mul_(activations[index] > 0)
        # d/da of -min_j Q_j / B and of alpha log pi / B (the tanh correction), then through tanh
        grad_actions = grad.sum(0)[:, OBS:] + (ALPHA / BATCH) * 2 * actions / (1 - actions**2 + EPSILON)
        grad_gaussian = grad_actions * (1 - actions**2)
        # mean: through the sample; log_std: through the sample's std and the -log_std term, inside the clamp
        grad_mean = grad_gaussian
        inside = (raw_log_std >= -20) & (raw_log_std <= 2)
        grad_log_std = (grad_gaussian * noise * std - ALPHA / BATCH) * inside
        last = actor_hidden[-1]
        self.mean_head[0].grad, self.mean_head[1].grad = last.t() @ grad_mean, grad_mean.sum(0)
        self.log_std_head[0].grad, self.log_std_head[1].grad = last.t() @ grad_log_std, grad_log_std.sum(0)
        grad_hidden = grad_mean @ self.mean_head[0].t() + grad_log_std @ self.log_std_head[0].t()
        for index in range(len(self.actor_layers) - 1, -1, -1):
            weight, bias = self.actor_layers[index]
            grad_hidden.mul_(actor_hidden[index + 1] > 0)
            weight.grad, bias.grad = actor_hidden[index].t() @ grad_hidden, grad_hidden.sum(0)
            if index > 0:
                grad_hidden = grad_hidden @ weight.t()
        self.actor_optimizer.step()
        self._polyak()
        return critic_loss, actor_loss

    def parameters(self) -> list[th.Tensor]:
        return [p.detach().clone() for p in self.actor_params + self.critic_params + self.target_params]


def sb3_update(name: str, seed: int = 0) -> Callable[[], None]:
    """One ``train(1, 256)`` call of SB3's SAC or GSAC delay 0 on a Pendulum replay buffer."""
    from stable_baselines3 import SAC

    from sb3_delayed import GSAC

    common = dict(learning_starts=300, batch_size=BATCH, buffer_size=100_000, seed=seed, verbose=0,
                  policy_kwargs={"net_arch": [HIDDEN, HIDDEN]})  # fmt: skip
    model = (
        SAC("MlpPolicy", "Pendulum-v1", **common)
        if name == "sac"
        else GSAC("MlpPolicy", "Pendulum-v1", delay=0, **common)
    )
    model.learn(600)
    return lambda: model.train(gradient_steps=1, batch_size=BATCH)


def timed(step: Callable[[], object], updates: int) -> float:
    """10th percentile of the process CPU time of one update, in ms."""
    times = []
    for _ in range(updates):
        start = time.process_time()
        step()
        times.append(time.process_time() - start)
    return float(np.percentile(times, 10) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--updates", type=int, default=200, help="updates timed per arm and round")
    parser.add_argument("--cpu", type=int, default=0, help="CPU core to run on; -1: no pinning")
    parser.add_argument("--out", default="results/throughput")
    args = parser.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    th.set_num_threads(1)
    th.set_flush_denormal(True)  # as GSAC's train() does, for every arm alike
    manual, autograd = HandWrittenUpdate(), HandWrittenUpdate()
    arms = {"sac": sb3_update("sac"), "gsac": sb3_update("gsac"), "autograd": autograd.autograd_step,
            "manual": manual.manual_step}  # fmt: skip
    for step in arms.values():  # warm
        for _ in range(30):
            step()
    rows = []
    for round_index in range(args.rounds):
        names = list(arms)[round_index % len(arms) :] + list(arms)[: round_index % len(arms)]
        for name in names:
            rows.append({"round": round_index, "arm": name, "ms_per_update": timed(arms[name], args.updates)})
    medians = {
        name: float(np.median([r["ms_per_update"] for r in rows if r["arm"] == name])) for name in arms
    }
    for name, value in medians.items():
        print(
            f"{name:<9} {value:6.2f} ms per update (CPU time, 10th percentile); "
            f"x SAC {medians['sac'] / value:.3f}"
        )
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "update_floor.csv"), "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=["round", "arm", "ms_per_update"])
        writer.writeheader()
        writer.writerows(rows)
    with open(os.path.join(args.out, "UPDATE_FLOOR_COMMAND.txt"), "w") as file:
        file.write("python benchmarks/update_floor.py " + shlex.join(sys.argv[1:]) + "\n")
        file.write(
            "medians: " + ", ".join(f"{name} {value:.3f} ms" for name, value in medians.items()) + "\n"
        )


if __name__ == "__main__":
    main()
