"""AMPPPO with the style reward off is rsl-rl's PPO: same rollout, same losses, same update.

AMPPPO re-implements PPO's minibatch loop (the discriminator steps on the same schedule and
the bound loss joins the actor loss), so nothing but this test keeps its PPO terms equal to
upstream's. Both algorithms get identical actor/critic weights, the same scripted rollout
(same observations, rewards, dones, time-outs, same global RNG for action sampling and the
minibatch shuffle) and one update; rewards, returns, loss means and every parameter after the
update must agree. The knobs that switch AMP off: style_weight 0 and task_weight 1 (the reward
is the task reward), bound_loss_coef 0. The discriminator still trains, but on no parameter of
the actor or critic.
"""

import copy
import inspect

import pytest
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from lucid_cli.config import load_config
from lucid_cli.llc.amp_ppo import AMPPPO
from lucid_cli.llc.train import runner_config

N_ENVS, STEPS, OBS, ACTIONS, LATENT, AMP_DIM = 16, 8, 6, 3, 4, 10
GROUPS = {"actor": ["policy", "latent"], "critic": ["critic", "latent"]}
# Large enough steps that ratios leave the clip range (a changed clip fails the test), small enough to stay fast.
PPO_OVERRIDES = {"learning_rate": 3e-3, "clip_param": 0.05, "num_learning_epochs": 3, "num_mini_batches": 4,
                 "entropy_coef": 0.01, "value_loss_coef": 0.5, "max_grad_norm": 0.5}
AMP_OFF = {"style_weight": 0.0, "task_weight": 1.0, "bound_loss_coef": 0.0}


def _obs(gen: torch.Generator) -> TensorDict:
    z = torch.randn(N_ENVS, LATENT, generator=gen)
    return TensorDict({
        "policy": torch.randn(N_ENVS, OBS, generator=gen),
        "critic": torch.randn(N_ENVS, OBS + 2, generator=gen),
        "latent": z / z.norm(dim=-1, keepdim=True),
    }, batch_size=[N_ENVS])


def _algorithms(**ppo) -> tuple[AMPPPO, PPO]:
    """AMPPPO from the project's runner config with AMP off, and upstream PPO on the same
    PPO knobs, actor/critic weights copied from one initialisation."""
    cfg = runner_config(load_config("smoke")["llc"], amp_obs_dim=AMP_DIM, seed=0)
    obs = _obs(torch.Generator().manual_seed(0))
    torch.manual_seed(0)
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    critic_class, critic_cfg = resolve_class(cfg["critic"])
    actor_cfg["distribution_cfg"]["learn_std"] = True  # the project fixes std; learnt, the entropy term has a gradient
    actor = actor_class(obs, GROUPS, "actor", ACTIONS, **actor_cfg)
    critic = critic_class(obs, GROUPS, "critic", 1, **critic_cfg)

    _, alg_cfg = resolve_class(cfg["algorithm"])
    alg_cfg.update({**PPO_OVERRIDES, **ppo, **AMP_OFF})
    upstream_keys = set(inspect.signature(PPO.__init__).parameters) - {"self", "actor", "critic", "storage"}
    upstream_cfg = {k: v for k, v in alg_cfg.items() if k in upstream_keys}

    def storage() -> RolloutStorage:
        return RolloutStorage("rl", N_ENVS, STEPS, obs, [ACTIONS], "cpu")

    amp = AMPPPO(copy.deepcopy(actor), copy.deepcopy(critic), storage(), **alg_cfg)
    demo = torch.Generator().manual_seed(7)  # its own generator: the global RNG must stay in step
    amp.attach_demo(lambda n: torch.randn(n, AMP_DIM, generator=demo))
    return amp, PPO(copy.deepcopy(actor), copy.deepcopy(critic), storage(), **upstream_cfg)


def _rollout(alg: PPO) -> None:
    """The runner's rollout phase on scripted data; the global seed fixes the sampled actions."""
    data = torch.Generator().manual_seed(1)
    torch.manual_seed(123)
    alg.train_mode()
    with torch.inference_mode():
        for _ in range(STEPS):
            obs = _obs(data)
            alg.act(obs)
            rewards = torch.randn(N_ENVS, generator=data)
            dones = torch.rand(N_ENVS, generator=data) < 0.15
            time_outs = dones & (torch.rand(N_ENVS, generator=data) < 0.5)
            extras = {"time_outs": time_outs.float(), "amp_obs": torch.randn(N_ENVS, AMP_DIM, generator=data)}
            alg.process_env_step(_obs(data), rewards, dones.long(), extras)
        alg.compute_returns(_obs(data))


def _close(a: torch.Tensor, b: torch.Tensor) -> bool:
    return torch.allclose(a, b, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("use_clipped_value_loss", [False, True])
@pytest.mark.parametrize("normalize_advantage_per_mini_batch", [False, True])
def test_amp_ppo_with_amp_off_matches_upstream_ppo(use_clipped_value_loss, normalize_advantage_per_mini_batch):
    amp, ppo = _algorithms(use_clipped_value_loss=use_clipped_value_loss,
                           normalize_advantage_per_mini_batch=normalize_advantage_per_mini_batch)
    for alg in (amp, ppo):
        _rollout(alg)
    for field in ("rewards", "values", "returns", "advantages", "actions", "actions_log_prob"):
        assert _close(getattr(amp.storage, field), getattr(ppo.storage, field)), field

    torch.manual_seed(456)  # the minibatch shuffle
    amp_losses = amp.update()
    torch.manual_seed(456)
    ppo_losses = ppo.update()

    for name in ("surrogate", "value", "entropy"):
        assert amp_losses[name] == pytest.approx(ppo_losses[name], rel=1e-6, abs=1e-7), name
    assert amp_losses["bound"] >= 0.0  # computed, but weighted 0
    for model in ("actor", "critic"):
        ours, theirs = getattr(amp, model).state_dict(), getattr(ppo, model).state_dict()
        assert ours.keys() == theirs.keys()
        for key in ours:
            assert _close(ours[key], theirs[key]), f"{model}.{key}"


def test_critic_warmup_holds_the_actor_while_the_critic_trains_as_upstream_then_lets_it_learn():
    amp, ppo = _algorithms(critic_warmup=1)
    start = {k: v.detach().clone() for k, v in amp.actor.named_parameters()}
    for alg in (amp, ppo):
        _rollout(alg)
        torch.manual_seed(456)
        alg.update()
    for key, value in amp.actor.named_parameters():
        assert torch.equal(value, start[key]), f"actor.{key} moved during the warm-up"
    for key, value in amp.critic.state_dict().items():  # the value loss alone moves the critic
        assert _close(value, ppo.critic.state_dict()[key]), f"critic.{key}"
    _rollout(amp)
    amp.update()
    assert any(not torch.equal(v, start[k]) for k, v in amp.actor.named_parameters()), "the actor never learns after the warm-up"
