"""Data-parallel AMP-PPO on CPU (gloo): two ranks, each holding half of one rollout, end an
update with identical parameters, and with the parameters one process reaches on the whole
rollout (tests/test_llc_train.py runs a two-rank stage end to end)."""

import os

import pytest
import torch
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from lucid_cli.config import load_config
from lucid_cli.errors import LucidError
from lucid_cli.llc import distributed
from lucid_cli.llc.amp_ppo import AMPPPO
from lucid_cli.llc.train import runner_config

N_ENVS, STEPS, OBS, ACTIONS, LATENT, AMP_DIM = 16, 8, 6, 3, 4, 10
GROUPS = {"actor": ["policy", "latent"], "critic": ["critic", "latent"]}
# one minibatch (a rank's mean gradient is then half of the union's), two epochs, the adaptive
# lr with a KL target it must move away from, so the ranks' KL has to be averaged too
PPO = {"learning_rate": 3e-3, "num_mini_batches": 1, "num_learning_epochs": 2, "schedule": "adaptive",
       "desired_kl": 1e-4, "normalize_advantage_per_mini_batch": False, "max_grad_norm": 0.5}


def _obs(gen: torch.Generator, n: int = N_ENVS) -> TensorDict:
    z = torch.randn(n, LATENT, generator=gen)
    return TensorDict({"policy": 3.0 + torch.randn(n, OBS, generator=gen), "critic": torch.randn(n, OBS + 2, generator=gen),
                       "latent": z / z.norm(dim=-1, keepdim=True)}, batch_size=[n])


def _alg(n_envs: int, multi: dict | None) -> AMPPPO:
    cfg = runner_config(load_config("smoke")["llc"], amp_obs_dim=AMP_DIM, seed=0)
    obs = _obs(torch.Generator().manual_seed(0), n_envs)
    torch.manual_seed(0)  # the same initial weights in every process
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    critic_class, critic_cfg = resolve_class(cfg["critic"])
    _, alg_cfg = resolve_class(cfg["algorithm"])
    alg_cfg.update(PPO)
    alg = AMPPPO(actor_class(obs, GROUPS, "actor", ACTIONS, **actor_cfg), critic_class(obs, GROUPS, "critic", 1, **critic_cfg),
                 RolloutStorage("rl", n_envs, STEPS, obs, [ACTIONS], "cpu"), multi_gpu_cfg=multi, **alg_cfg)
    demo = torch.Generator().manual_seed(7 + (multi or {}).get("global_rank", 0))
    alg.attach_demo(lambda n: torch.randn(n, AMP_DIM, generator=demo))
    return alg


def _union_rollout() -> tuple[AMPPPO, TensorDict]:
    """One process's scripted rollout of all N_ENVS envs (deterministic, so every process can
    make the same one); returns the algorithm and the observation after the last step."""
    alg = _alg(N_ENVS, None)
    data = torch.Generator().manual_seed(1)
    torch.manual_seed(123)
    alg.train_mode()
    with torch.inference_mode():
        for _ in range(STEPS):
            alg.act(_obs(data))
            dones = torch.rand(N_ENVS, generator=data) < 0.15
            extras = {"time_outs": (dones & (torch.rand(N_ENVS, generator=data) < 0.5)).float(),
                      "amp_obs": torch.randn(N_ENVS, AMP_DIM, generator=data)}
            alg.process_env_step(_obs(data), 2.0 + torch.randn(N_ENVS, generator=data), dones.long(), extras)
    return alg, _obs(data)


def _take_envs(src: AMPPPO, dst: AMPPPO, envs: slice) -> None:
    """dst's storage and AMP windows := src's for the env slice; dst's weights := src's."""
    s, d = src.storage, dst.storage
    for name, value in vars(s).items():
        if isinstance(value, (torch.Tensor, TensorDict)) and value.dim() >= 2 and value.shape[1] == s.num_envs:
            setattr(d, name, value[:, envs].clone())
    d.distribution_params = tuple(p[:, envs].clone() for p in s.distribution_params)
    d.step = s.step
    dst.amp_rollout.copy_(src.amp_rollout[:, envs])
    for model in ("actor", "critic", "discriminator"):
        getattr(dst, model).load_state_dict(getattr(src, model).state_dict())


def _params(alg: AMPPPO) -> dict:
    out = {f"{m}.{k}": v.detach().clone() for m in ("actor", "critic", "discriminator")
           for k, v in getattr(alg, m).state_dict().items()}
    out["lr"] = torch.tensor(alg.learning_rate)
    return out


def _rank_update(out_dir: str) -> None:
    rank, size = distributed.world()
    distributed.init_process_group("cpu")
    union, last_obs = _union_rollout()
    mine = _alg(N_ENVS // size, distributed.multi_gpu_config())
    envs = slice(rank * N_ENVS // size, (rank + 1) * N_ENVS // size)
    _take_envs(union, mine, envs)
    mine.train_mode()
    with torch.inference_mode():
        mine.compute_returns(last_obs[envs])
    torch.manual_seed(456 + rank)  # a rank's own shuffle: one minibatch is the whole half in any order
    mine.update()
    torch.save(_params(mine), os.path.join(out_dir, f"rank{rank}.pt"))


@pytest.fixture(scope="module")
def two_ranks(tmp_path_factory):
    out = tmp_path_factory.mktemp("ranks")
    distributed.launch(2, _rank_update, (str(out),), what="test")
    return [torch.load(out / f"rank{r}.pt") for r in range(2)]


def test_ranks_hold_identical_parameters_after_an_update(two_ranks):
    a, b = two_ranks
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_two_ranks_update_as_one_process_on_the_union_batch(two_ranks):
    union, last_obs = _union_rollout()
    with torch.inference_mode():
        union.compute_returns(last_obs)
    before = _params(union)
    union.update()
    alone = _params(union)
    assert alone["lr"] != before["lr"], "the KL target did not move the lr: the test would not see the KL average"
    for key, value in alone.items():
        if key.startswith("discriminator."):  # its windows are sampled per process
            continue
        assert torch.allclose(two_ranks[0][key], value, rtol=1e-5, atol=1e-6), key


def test_a_failing_rank_is_named_in_one_line():
    def fail():
        if distributed.world()[0] == 1:
            raise LucidError("llc.ppo.num_envs must be even")

    with pytest.raises(LucidError, match=r"^stage x: rank 1 of 2 failed: llc.ppo.num_envs must be even$"):
        distributed.launch(2, fail, (), what="stage x")


def _rank_lr(out_dir: str) -> None:
    """Rank 0's policy moved by a KL of 8 x desired_kl, rank 1's by 0.1 x: alone they would
    divide and multiply the lr; with the KL averaged (4.05 x) both divide it by 1.5."""
    rank, _ = distributed.world()
    distributed.init_process_group("cpu")
    alg = _alg(N_ENVS, distributed.multi_gpu_config())
    std = torch.full((N_ENVS, ACTIONS), 0.1)
    kl = (8.0 if rank == 0 else 0.1) * alg.desired_kl  # Gaussian KL of a mean shift: ACTIONS * shift^2 / (2 std^2)
    shift = (2 * kl / ACTIONS) ** 0.5 * 0.1
    alg._adapt_learning_rate((torch.zeros(N_ENVS, ACTIONS), std), (torch.full((N_ENVS, ACTIONS), shift), std))
    torch.save(torch.tensor(alg.learning_rate), os.path.join(out_dir, f"lr{rank}.pt"))


def test_ranks_adapt_the_learning_rate_on_their_mean_kl(tmp_path):
    distributed.launch(2, _rank_lr, (str(tmp_path),), what="test")
    lrs = [float(torch.load(tmp_path / f"lr{r}.pt")) for r in range(2)]
    assert lrs == pytest.approx([PPO["learning_rate"] / 1.5] * 2)
