"""AMP-PPO: rsl-rl's PPO with an adversarial style reward, selected by
`algorithm.class_name: "lucid_cli.llc.amp_ppo:AMPPPO"`.

Kept from rsl-rl: the runner, rollout storage, GAE, time-out bootstrapping and logging.
Added here:
- process_env_step: r = task_weight * r_task + style_weight * r_D(amp_obs) (+ the ASE encoder
  reward for the unstructured latent), using `extras["amp_obs"]` of the step (computed by the
  env before auto-reset), with a finiteness guard on observations, rewards and AMP features;
- update: the PPO loss (kept equal to upstream's by tests/test_amp_ppo_parity.py) plus the
  action bound loss (ASE: weight 10 on means outside [-1, 1]) and, for the unstructured latent,
  ASE's diversity loss; the discriminator (and ASE encoder) trained on the same minibatch
  schedule against demo windows and a replay of older policy windows;
- save/load of the discriminator and its optimiser with every checkpoint;
- a warm-up (`critic_warmup` iterations at a stage's start) that trains the critic and the
  discriminator while the actor is held.
Learning-rate schedule constant (ASE) or rsl-rl's adaptive KL rule (`llc.ppo.schedule`).
Data-parallel ranks (llc/distributed.py) average the actor, critic and discriminator gradients,
the KL of the adaptive rule and the advantage statistics; RND and symmetry are not used.
"""

from __future__ import annotations

from typing import Callable

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.algorithms import PPO
from rsl_rl.utils.utils import reduce_gradients_in_buckets
from tensordict import TensorDict

from lucid_cli.config.choices import LR_SCHEDULES
from lucid_cli.errors import LucidError
from lucid_cli.llc.discriminator import Discriminator, ReplayBuffer
from lucid_cli.llc.distributed import all_reduce_mean, normalize_globally
from lucid_cli.llc.latent import hypersphere_latent
from lucid_cli.llc.models import LATENT_GROUP

DemoSampler = Callable[[int], torch.Tensor]


class NonFiniteError(LucidError):
    """A NaN or inf in a loss term or an observation; carries the term and the iteration."""

    def __init__(self, term: str, iteration: int) -> None:
        self.term, self.iteration = term, iteration
        super().__init__(f"NaN/inf in {term} at iteration {iteration}")


def bound_loss(mu: torch.Tensor, bound: float = 1.0) -> torch.Tensor:
    """ASE's action bound loss: squared excess of the action means beyond [-bound, bound]."""
    excess = F.relu(mu - bound).pow(2) + F.relu(-bound - mu).pow(2)
    return excess.sum(dim=-1).mean()


def diversity_loss(mu: torch.Tensor, mu_other: torch.Tensor, z: torch.Tensor, z_other: torch.Tensor) -> torch.Tensor:
    """ASE: (1 - a_diff / (z_diff + 1e-5))^2 with clipped action means under z and z'."""
    a_diff = (mu.clamp(-1, 1) - mu_other.clamp(-1, 1)).pow(2).mean(dim=-1)
    z_diff = 0.5 - 0.5 * (z * z_other).sum(dim=-1)
    return (1.0 - a_diff / (z_diff + 1e-5)).pow(2).mean()


class AMPPPO(PPO):
    def __init__(
        self,
        actor,
        critic,
        storage,
        amp_obs_dim: int,
        disc_hidden: list[int] | tuple[int, ...] = (1024, 512),
        style_weight: float = 0.5,
        task_weight: float = 0.5,
        reward_scale: float = 2.0,
        grad_penalty: float = 5.0,
        logit_reg: float = 0.01,
        weight_decay: float = 1.0e-4,
        replay_size: int = 200_000,
        replay_keep_prob: float = 0.01,
        demo_batch: int = 4096,
        disc_learning_rate: float | None = None,
        bound_loss_coef: float = 10.0,
        critic_warmup: int = 0,
        latent_kind: str = "structured",
        encoder_loss_weight: float = 5.0,
        encoder_reward_weight: float = 0.5,
        diversity_weight: float = 0.01,
        seed: int = 0,
        **ppo_kwargs,
    ) -> None:
        ppo_kwargs.setdefault("schedule", "fixed")
        if ppo_kwargs["schedule"] not in LR_SCHEDULES:
            raise ValueError(f"AMPPPO schedule {ppo_kwargs['schedule']!r}: use fixed (ASE) or adaptive (rsl-rl's KL rule)")
        super().__init__(actor, critic, storage, **ppo_kwargs)
        self.unstructured = latent_kind == "unstructured"
        self.style_weight, self.task_weight, self.reward_scale = style_weight, task_weight, reward_scale
        self.grad_penalty, self.logit_reg, self.weight_decay = grad_penalty, logit_reg, weight_decay
        self.demo_batch, self.bound_loss_coef = int(demo_batch), bound_loss_coef
        self.critic_warmup = int(critic_warmup)
        self.encoder_loss_weight, self.encoder_reward_weight = encoder_loss_weight, encoder_reward_weight
        self.diversity_weight = diversity_weight
        latent_dim = getattr(actor, "latent_dim", 0)
        self.discriminator = Discriminator(
            amp_obs_dim, list(disc_hidden), encoder_dim=latent_dim if self.unstructured else 0
        ).to(self.device)
        self.disc_optimizer = torch.optim.Adam(
            self.discriminator.parameters(), lr=disc_learning_rate or self.learning_rate
        )
        self.replay = ReplayBuffer(replay_size, amp_obs_dim, replay_keep_prob, seed=seed, device=self.device)
        self.generator = torch.Generator(device=self.device).manual_seed(seed + 1)
        # One AMP window per stored transition, allocated outside inference mode so it can train.
        self.amp_rollout = torch.zeros(
            storage.num_transitions_per_env, storage.num_envs, amp_obs_dim, device=self.device
        )
        self.demo_sampler: DemoSampler | None = None
        self.iteration = 0
        self._step_stats: dict[str, float] = {}
        self._reset_step_stats()

    # --- wiring -------------------------------------------------------------------------
    def attach_demo(self, sampler: DemoSampler) -> None:
        """Where demo windows come from: `sampler(n) -> (n, amp_obs_dim)` reference windows."""
        self.demo_sampler = sampler

    def _demo(self, n: int) -> torch.Tensor:
        if self.demo_sampler is None:
            raise RuntimeError("AMPPPO has no demo source; call attach_demo(sampler) before training")
        return self.demo_sampler(n).to(self.device, torch.float32)

    def _check(self, term: str, value: torch.Tensor) -> None:
        if not torch.isfinite(value).all():
            raise NonFiniteError(term, self.iteration)

    @property
    def _actor_held(self) -> bool:
        """In the stage's first `critic_warmup` iterations only the critic and discriminator learn."""
        return self.iteration < self.critic_warmup

    def _reset_step_stats(self) -> None:
        self._step_stats = {"task": 0.0, "style": 0.0, "encoder": 0.0, "steps": 0}

    # --- rollout ------------------------------------------------------------------------
    def process_env_step(self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        for key, value in obs.items():
            self._check(f"observation group '{key}'", value)
        self._check("task reward", rewards)
        if "amp_obs" not in extras:
            raise KeyError("the env's extras carry no 'amp_obs' (AMP-PPO needs the per-step AMP window)")
        amp = extras["amp_obs"].to(self.device, torch.float32)
        self._check("extras['amp_obs']", amp)
        self.amp_rollout[self.storage.step].copy_(amp)

        task = rewards.to(self.device).float()
        style = self.discriminator.style_reward(amp, self.reward_scale)
        total = self.task_weight * task + self.style_weight * style
        if self.unstructured:
            q = self.discriminator.encode(amp)
            encoder_reward = torch.clamp((q * self.transition.observations[LATENT_GROUP]).sum(-1), min=0.0)
            total = total + self.encoder_reward_weight * encoder_reward
            self._step_stats["encoder"] += encoder_reward.mean().item()
        self._step_stats["task"] += task.mean().item()
        self._step_stats["style"] += style.mean().item()
        self._step_stats["steps"] += 1

        # Upstream records the step: time-out bootstrapping, storage, recurrent resets.
        super().process_env_step(obs, total, dones, extras)

    # --- learning -----------------------------------------------------------------------
    def _adapt_learning_rate(self, old_params, new_params) -> None:
        """rsl-rl's adaptive rule on the actor-critic optimiser (the discriminator's lr stays):
        KL above 2 x desired_kl divides the lr by 1.5, below half of it multiplies by 1.5."""
        with torch.inference_mode():  # every rank sees the mean KL of all ranks, so their lrs agree
            kl = float(all_reduce_mean(torch.mean(self.actor.get_kl_divergence(old_params, new_params))))
        if kl > self.desired_kl * 2.0:
            self.learning_rate = max(1e-5, self.learning_rate / 1.5)
        elif 0.0 < kl < self.desired_kl / 2.0:
            self.learning_rate = min(1e-2, self.learning_rate * 1.5)
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate

    def compute_returns(self, obs: TensorDict) -> None:
        """Upstream's returns; across data-parallel ranks, advantages are normalised with the
        statistics of all ranks' samples (upstream normalises each rank's own)."""
        if not self.is_multi_gpu or self.normalize_advantage_per_mini_batch:
            return super().compute_returns(obs)
        self.normalize_advantage_per_mini_batch = True  # upstream then leaves them raw
        try:
            super().compute_returns(obs)
        finally:
            self.normalize_advantage_per_mini_batch = False
        self.storage.advantages = normalize_globally(self.storage.advantages)

    def broadcast_parameters(self) -> None:
        """Rank 0's actor, critic and discriminator (with its normaliser) on every rank."""
        super().broadcast_parameters()
        for tensor in self.discriminator.state_dict().values():
            torch.distributed.broadcast(tensor, src=0)

    def _ppo_terms(self, batch) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The actor-critic loss of one minibatch under the current parameters: rsl-rl's clipped
        surrogate and value loss, minus the entropy bonus, plus ASE's action-bound penalty (and,
        for the unstructured latent, ASE's diversity term)."""
        self.actor(batch.observations, stochastic_output=True)
        log_prob = self.actor.get_output_log_prob(batch.actions)
        if self.schedule == "adaptive" and self.desired_kl is not None and not self._actor_held:
            self._adapt_learning_rate(batch.old_distribution_params, self.actor.output_distribution_params)
        mu = self.actor.output_mean
        entropy = self.actor.output_entropy
        values = self.critic(batch.observations)
        advantages = torch.squeeze(batch.advantages)
        if self.normalize_advantage_per_mini_batch:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        ratio = torch.exp(log_prob - torch.squeeze(batch.old_actions_log_prob))
        surrogate = torch.max(
            -advantages * ratio, -advantages * torch.clamp(ratio, 1.0 - self.clip_param, 1.0 + self.clip_param)
        ).mean()
        if self.use_clipped_value_loss:
            clipped = batch.values + (values - batch.values).clamp(-self.clip_param, self.clip_param)
            value_loss = torch.max((values - batch.returns).pow(2), (clipped - batch.returns).pow(2)).mean()
        else:
            value_loss = (batch.returns - values).pow(2).mean()
        b_loss = bound_loss(mu)
        loss = (
            surrogate
            + self.value_loss_coef * value_loss
            - self.entropy_coef * entropy.mean()
            + self.bound_loss_coef * b_loss
        )
        terms = {"surrogate": surrogate, "value": value_loss, "bound": b_loss, "entropy": entropy.mean()}
        if self.unstructured and self.diversity_weight > 0:
            z = batch.observations[LATENT_GROUP]
            z_other = hypersphere_latent(z.shape[0], z.shape[1], self.generator, self.device)
            other = batch.observations.clone()
            other[LATENT_GROUP] = z_other
            mu_other = self.actor(other)
            div = diversity_loss(mu, mu_other, z, z_other)
            loss = loss + self.diversity_weight * div
            terms["diversity"] = div
        return loss, terms

    def _disc_terms(self, amp_policy: torch.Tensor, latents: torch.Tensor | None,
                    disc_batch: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The discriminator loss of one minibatch (paper Eq. 2, AMP): a slice of this rollout's
        windows plus replayed older ones against demo windows (and ASE's encoder loss for the
        unstructured latent)."""
        idx = torch.randint(0, amp_policy.shape[0], (disc_batch,), generator=self.generator, device=self.device)
        policy_windows = amp_policy[idx]
        if self.replay.size > 0:
            policy_windows = torch.cat([policy_windows, self.replay.sample(disc_batch)])
        disc_loss, terms = self.discriminator.loss(
            self._demo(disc_batch), policy_windows, self.grad_penalty, self.logit_reg, self.weight_decay
        )
        if self.unstructured:
            q = self.discriminator.encode(amp_policy[idx])
            enc = -(q * latents[idx]).sum(-1).mean()
            disc_loss = disc_loss + self.encoder_loss_weight * enc
            terms["encoder"] = enc
        terms["disc_total"] = disc_loss
        return disc_loss, terms

    def _step(self, loss: torch.Tensor, disc_loss: torch.Tensor) -> None:
        """One optimiser step of the actor-critic and one of the discriminator (gradients averaged
        over data-parallel ranks first)."""
        self.optimizer.zero_grad()
        loss.backward()
        if self.is_multi_gpu:  # data-parallel ranks: average the gradients before clipping
            self.reduce_parameters()
        if self._actor_held:  # Adam leaves a parameter without a gradient as it is
            self.actor.zero_grad(set_to_none=True)
        else:
            nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
        nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
        self.optimizer.step()
        self.disc_optimizer.zero_grad()
        disc_loss.backward()
        if self.is_multi_gpu:
            reduce_gradients_in_buckets(self.discriminator.parameters(), self.gpu_world_size, self.grad_reduce_bucket_mb)
        self.disc_optimizer.step()

    def update(self) -> dict[str, float]:
        n_updates = self.num_learning_epochs * self.num_mini_batches
        amp_policy = self.amp_rollout.flatten(0, 1)
        n_samples = amp_policy.shape[0]
        disc_batch = max(1, min(self.demo_batch, n_samples // self.num_mini_batches))
        latents = self.storage.observations[LATENT_GROUP].flatten(0, 1) if self.unstructured else None

        # Normalisation statistics from this rollout and a demo sample of the same size.
        self.discriminator.update_normalization(torch.cat([amp_policy, self._demo(min(n_samples, 4 * disc_batch))]))

        sums: dict[str, float] = {}
        for batch in self.storage.mini_batch_generator(self.num_mini_batches, self.num_learning_epochs):
            loss, terms = self._ppo_terms(batch)
            disc_loss, disc_terms = self._disc_terms(amp_policy, latents, disc_batch)
            terms.update(disc_terms)
            for name, value in terms.items():
                self._check(f"loss term '{name}'", value)
            self._step(loss, disc_loss)
            for name, value in terms.items():
                sums[name] = sums.get(name, 0.0) + float(value.detach())

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)
        self.replay.insert(amp_policy)
        self.storage.clear()

        out = {name: value / n_updates for name, value in sums.items()}
        steps = max(1, self._step_stats["steps"])
        # Names with a "/" are written to TensorBoard under that name (see train.StageLogger).
        out["Reward/task"] = self._step_stats["task"] / steps
        out["Reward/style"] = self._step_stats["style"] / steps
        if self.unstructured:
            out["Reward/encoder"] = self._step_stats["encoder"] / steps
        out["Disc/acc_demo"] = out.pop("disc_acc_demo")
        out["Disc/acc_policy"] = out.pop("disc_acc_policy")
        self._reset_step_stats()
        self.iteration += 1
        return out

    # --- modes and checkpoints ----------------------------------------------------------
    def train_mode(self) -> None:
        super().train_mode()
        self.discriminator.train()

    def eval_mode(self) -> None:
        super().eval_mode()
        self.discriminator.eval()

    def save(self) -> dict:
        saved = super().save()
        saved["discriminator_state_dict"] = self.discriminator.state_dict()
        saved["disc_optimizer_state_dict"] = self.disc_optimizer.state_dict()
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        if load_cfg is None:
            load_cfg = {"actor": True, "critic": True, "optimizer": True, "iteration": True, "discriminator": True}
        result = super().load(loaded_dict, load_cfg, strict)
        if load_cfg.get("discriminator") and "discriminator_state_dict" in loaded_dict:
            self.discriminator.load_state_dict(loaded_dict["discriminator_state_dict"], strict=strict)
            if load_cfg.get("optimizer"):
                self.disc_optimizer.load_state_dict(loaded_dict["disc_optimizer_state_dict"])
        return result
