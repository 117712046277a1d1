"""Imagination rollouts and the actor-critic update of LUCID's HLC (paper Eq. 7-9, Algorithm 1 l. 15-19).

`imagine` unrolls the actor in the world model for Q macro steps from real start states:
states s_0..s_Q, actions a_0..a_{Q-1}, rewards r_t = r^H(s_t, a_t, s_{t+1}) from the same state-based
reward as the real env, and zeta_t = sigmoid(h(s_t)). Imagined flags are sampled from the
predicted Bernoulli probabilities, so a flag either flips or not, as it does in reality; the
layout's sticky flags (an object placed, the task done) stay set once set, as real ones do, so
an imagined object cannot be placed twice and pay its bonus twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from lucid_cli.hlc.actor_critic import Actor, Critic, actor_loss, bc_loss, critic_loss, ema_update, make_slow
from lucid_cli.hlc.distribution import HLAction
from lucid_cli.hlc.returns import ReturnScale, discount_weights, lambda_returns
from lucid_cli.wm.model import WorldModel


@torch.no_grad()
def imagine(wm: WorldModel, actor: Actor, s_c: torch.Tensor, s_f: torch.Tensor, horizon: int, reward_fn, generator: torch.Generator | None = None) -> dict:
    """If `reward_fn` has `task_done(s_f)`, a completed task ends the imagined episode as it ends a
    real one: zeta_t is multiplied by 0 once s_{t+1} completes the task (no value beyond it)."""
    done_fn = getattr(reward_fn, "task_done", None)
    layout = getattr(reward_fn, "layout", None)
    sticky = list(layout.sticky_flags) if layout is not None else []
    sc, sf, acts, rew, cont = [s_c], [s_f], [], [], []
    for _ in range(horizon):
        a = actor(sc[-1], sf[-1]).sample()
        p = wm.predict(sc[-1], sf[-1], a.skill, a.offset, a.gate)
        f_next = torch.bernoulli(p["flag_prob"], generator=generator)
        if sticky:
            f_next[:, sticky] = torch.maximum(f_next[:, sticky], sf[-1][:, sticky])
        rew.append(reward_fn(sc[-1], sf[-1], a, p["s_c"], f_next))
        zeta = p["cont"]
        if done_fn is not None:
            zeta = zeta * (~done_fn(f_next)).to(zeta.dtype)
        cont.append(zeta)
        acts.append(a)
        sc.append(p["s_c"])
        sf.append(f_next)
    return {
        "s_c": torch.stack(sc), "s_f": torch.stack(sf),  # (Q + 1, B, .)
        "action": HLAction(*(torch.stack([getattr(a, f) for a in acts]) for f in ("skill", "u", "offset", "gate"))),
        "reward": torch.stack(rew), "cont": torch.stack(cont),  # (Q, B)
    }


@dataclass
class ACConfig:
    """The actor-critic's knobs: keys of configs/base.yaml's `hlc:` section, which holds the
    values and their sources (DreamerV3); no defaults here."""

    hidden: tuple
    gamma: float
    lambda_ret: float
    entropy_coef: float
    actor_lr: float
    critic_lr: float
    actor_grad_clip: float
    critic_grad_clip: float
    critic_bins: int
    slow_critic_rate: float
    slow_critic_weight: float
    imagine_horizon: int
    bc_heads: str

    @classmethod
    def from_config(cls, hlc: dict) -> "ACConfig":
        """From a loaded `hlc:` section: its keys that are fields (the rest belong to the trainer)."""
        keys = cls.__dataclass_fields__
        return cls(**{k: (tuple(v) if k == "hidden" else v) for k, v in hlc.items() if k in keys})


class ActorCritic:
    """Actor, critic, slow critic, their optimizers and the return scale, with one update step."""

    def __init__(self, d_c: int, d_f: int, n_skills: int, offset_max: float, cfg: ACConfig):
        self.cfg = cfg
        self.actor = Actor(d_c, d_f, n_skills, offset_max, cfg.hidden)
        self.critic = Critic(d_c, d_f, cfg.hidden, cfg.critic_bins)
        self.slow = make_slow(self.critic)
        # DreamerV3 2023: actor and critic Adam lr 3e-5, eps 1e-5, clip 100
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, eps=1e-5)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, eps=1e-5)
        self.scale = ReturnScale()

    def observe(self, s_c: torch.Tensor) -> None:
        """Update the input statistics of actor and critic from real states."""
        self.actor.norm.update(s_c)
        self.critic.norm.update(s_c)

    def _step(self, opt, params, loss, clip) -> float:
        if not torch.isfinite(loss):
            from lucid_cli.errors import LucidError

            raise LucidError("HLC actor or critic loss became NaN/inf; lower hlc.actor_lr / hlc.critic_lr "
                             "(the last checkpoint in the stage's work folder is kept)")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        g = float(torch.nn.utils.clip_grad_norm_(params, clip))
        opt.step()
        return g

    def update_imagined(self, traj: dict, start_oracle: torch.Tensor | None = None, beta_bc: float = 0.0) -> dict:
        """Critic then actor on one imagined batch; the BC term uses the real start states s_0."""
        c = self.cfg
        s_c, s_f, a = traj["s_c"], traj["s_f"], traj["action"]
        Q = traj["reward"].shape[0]
        with torch.no_grad():
            v = self.critic.value(s_c, s_f)  # (Q + 1, B), targets bootstrap from the online critic
            ret = lambda_returns(traj["reward"], traj["cont"], v, c.gamma, c.lambda_ret)
            w = discount_weights(traj["cont"], c.gamma)
            scale = self.scale.update(ret)
            adv = (ret - v[:Q]) / max(scale, 1e-8)

        closs, m = critic_loss(self.critic, self.slow, s_c[:Q], s_f[:Q], ret, w, c.slow_critic_weight)
        m["critic/grad_norm"] = self._step(self.critic_opt, self.critic.parameters(), closs, c.critic_grad_clip)

        dist = self.actor(s_c[:Q], s_f[:Q])
        aloss, am = actor_loss(dist, a, adv, w, c.entropy_coef)
        m.update(am)
        loss = aloss
        if start_oracle is not None and beta_bc > 0:
            bc = bc_loss(self.actor(s_c[0], s_f[0]), start_oracle, c.bc_heads)
            loss = loss + beta_bc * bc
            m["actor/bc"] = float(bc.detach())
        m["actor/grad_norm"] = self._step(self.actor_opt, self.actor.parameters(), loss, c.actor_grad_clip)
        ema_update(self.slow, self.critic, c.slow_critic_rate)
        m.update({
            "imagined/return": float(ret[0].mean()),
            "imagined/reward": float(traj["reward"].sum(0).mean()),
            "imagined/cont": float(traj["cont"].mean()),
            "imagined/value": float(v[0].mean()),
            "return_scale": scale,
        })
        return m

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "slow": self.slow.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(), "scale": self.scale.state_dict(),
        }

    def load_state_dict(self, sd: dict) -> None:
        self.actor.load_state_dict(sd["actor"])
        self.critic.load_state_dict(sd["critic"])
        self.slow.load_state_dict(sd["slow"])
        self.actor_opt.load_state_dict(sd["actor_opt"])
        self.critic_opt.load_state_dict(sd["critic_opt"])
        self.scale.load_state_dict(sd["scale"])
