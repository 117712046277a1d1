"""The model-free HLC baseline (the paper's WM ablation): PPO on real macro transitions only.

Same actor, distributional critic (with its slow-critic regularizer), action distribution,
reward, return-scale-normalized advantages and oracle BC warm start as LUCID; the lambda
returns come from real rollouts instead of imagined ones, and the actor takes PPO's clipped
surrogate (the ratio of the summed component log-probs) instead of plain REINFORCE.

Returns on real data: V_t = r_t + gamma c_t [(1 - lambda) v(s_{t+1}) + lambda V_{t+1}], where
c_t = 0 on a failure or a completed task, the trace is cut at every episode end (time-outs
bootstrap from v of the true last state), and the rollout's last step bootstraps from v.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from lucid_cli.hlc.actor_critic import bc_loss, critic_loss, ema_update
from lucid_cli.hlc.distribution import HLAction
from lucid_cli.hlc.returns import lambda_returns


@dataclass
class PPOConfig:
    """The baseline's knobs: keys of configs/base.yaml's `hlc:` section (values there)."""

    mf_rollout: int             # macro steps per env per iteration
    mf_epochs: int
    mf_minibatches: int
    mf_clip: float
    gamma: float
    lambda_ret: float
    entropy_coef: float

    @classmethod
    def from_config(cls, hlc: dict) -> "PPOConfig":
        return cls(**{k: v for k, v in hlc.items() if k in cls.__dataclass_fields__})


def real_returns(agent, st: dict, reward: torch.Tensor, task_done: torch.Tensor, gamma: float,
                 lam: float) -> tuple[torch.Tensor, torch.Tensor, float]:
    """(lambda returns, advantages, return scale) of a real rollout st of (T, B, ...) fields.
    The continuation is zeroed where a transition completed the task (no value after success,
    while a time-out bootstraps from the true last state), and the trace restarts at every episode
    end; advantages are (return - v) over the return scale, as LUCID's actor sees them."""
    cont = st["cont"] * (~((st["done"] > 0.5) & (st["cont"] > 0.5) & task_done)).float()
    with torch.no_grad():
        v = agent.critic.value(st["s_c"], st["s_f"])
        v_next = agent.critic.value(st["s_c_next"], st["s_f_next"])
        # lambda_returns reads value[t + 1] = v(s_{t+1}); value[0] (here a copy) is never read
        ret = lambda_returns(reward, cont, torch.cat([v_next[:1], v_next]), gamma, lam, done=st["done"])
        scale = agent.scale.update(ret)
    return ret, (ret - v) / max(scale, 1e-8), scale


def surrogate_loss(log_prob: torch.Tensor, old_log_prob: torch.Tensor, adv: torch.Tensor, entropy: torch.Tensor,
                   clip: float, entropy_coef: float) -> tuple[torch.Tensor, torch.Tensor]:
    """PPO's clipped surrogate with an entropy bonus, as a loss to minimise, and the share of
    ratios outside [1 - clip, 1 + clip]."""
    ratio = (log_prob - old_log_prob).exp()
    surr = torch.minimum(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv)
    return -(surr + entropy_coef * entropy).mean(), ((ratio - 1).abs() > clip).float().mean()


class PPOTrainer:
    def __init__(self, agent, cfg: PPOConfig, device: str = "cpu"):
        self.agent, self.cfg, self.device = agent, cfg, device

    def iterate(self, collector, beta: float) -> tuple[dict, dict]:
        c, ag = self.cfg, self.agent
        chunks, acts, logps, rewards = [], [], [], []
        for _ in range(c.mf_rollout):
            s_c, s_f = collector.s_c.to(self.device), collector.s_f.to(self.device)
            with torch.no_grad():
                dist = ag.actor(s_c, s_f)
                a = dist.sample()
                logps.append(dist.log_prob(a))
            rows, r, out = collector.step(a)
            ag.observe(rows["s_c"].to(self.device))
            chunks.append(rows)
            acts.append(a)
            rewards.append(r)
        T = len(chunks)
        st = {k: torch.stack([ch[k].to(self.device) for ch in chunks]) for k in chunks[0]}  # (T, B, ...)
        action = HLAction(*(torch.stack([getattr(a, f) for a in acts]) for f in ("skill", "u", "offset", "gate")))
        reward, old_logp = torch.stack(rewards).to(self.device), torch.stack(logps)
        ret, adv, scale = real_returns(ag, st, reward, self._task_done(collector, st), c.gamma, c.lambda_ret)

        flat = lambda x: x.reshape(T * x.shape[1], *x.shape[2:])
        S_c, S_f, RET, ADV, OLD, OR = flat(st["s_c"]), flat(st["s_f"]), flat(ret), flat(adv), flat(old_logp), flat(st["oracle"])
        A = HLAction(*(flat(getattr(action, f)) for f in ("skill", "u", "offset", "gate")))
        n = S_c.shape[0]
        mb = max(1, n // c.mf_minibatches)
        m: dict = {}
        ones = torch.ones(mb, device=self.device)
        for _ in range(c.mf_epochs):
            perm = torch.randperm(n, device=self.device)
            for i in range(0, n - mb + 1, mb):
                idx = perm[i:i + mb]
                closs, cm = critic_loss(ag.critic, ag.slow, S_c[idx], S_f[idx], RET[idx], ones[: len(idx)], ag.cfg.slow_critic_weight)
                cm["critic/grad_norm"] = ag._step(ag.critic_opt, ag.critic.parameters(), closs, ag.cfg.critic_grad_clip)
                dist = ag.actor(S_c[idx], S_f[idx])
                ent = dist.entropy()
                loss, clip_frac = surrogate_loss(dist.log_prob(A.index(idx)), OLD[idx], ADV[idx], ent, c.mf_clip, c.entropy_coef)
                if beta > 0:
                    bc = bc_loss(dist, OR[idx], ag.cfg.bc_heads)
                    loss = loss + beta * bc
                    cm["actor/bc"] = float(bc.detach())
                cm["actor/grad_norm"] = ag._step(ag.actor_opt, ag.actor.parameters(), loss, ag.cfg.actor_grad_clip)
                ema_update(ag.slow, ag.critic, ag.cfg.slow_critic_rate)
                cm.update({"actor/loss": float(loss.detach()), "actor/entropy": float(ent.detach().mean()), "mf/clip_frac": float(clip_frac)})
                m = cm
        rows = {k: flat(v) for k, v in st.items()}
        m.update({"real/reward_per_step": float(reward.mean()), "mf/return": float(ret[0].mean()), "return_scale": scale})
        return rows, m

    @staticmethod
    def _task_done(collector, st) -> torch.Tensor:
        """Where the transition completed the task: no future value after success."""
        lay = collector.env.layout
        f = st["s_f_next"]
        if lay.task_flag is not None:
            return f[..., lay.task_flag] > 0.5
        return f[..., list(lay.subtask_flags)].prod(-1) > 0.5
