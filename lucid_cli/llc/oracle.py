"""The oracle psi(s^L, g): which of the five skills the current interaction phase calls for.

One geometric rule over the active object, shared by LLC training (the skill c of Eq. 3), the
prefill labels and the HLC's behaviour-cloning warm start. Thresholds follow TokenHSI/HumanVLA
(algorithms.md: "near" 0.5-0.7 m, "lifted" > 0.1-0.2 m above rest, "at target" 0.3 m in xy).

Phases, checked from the last to the first so a later phase wins:

    placed and root within `transit_clear` of the placed object -> transit   (4)
    placed and farther                                          -> locomotion (0) (heading on)
    (in chains the env moves on to the next object at once: the previously placed object,
    if given, gives transit while the root is within `transit_clear` of it and the new
    active object is neither near nor lifted)
    object within `target_xy` of its goal (xy)                  -> release   (3)
    object lifted > `lift` above rest and hands within `hold`   -> transport (2)
    root within `near` of the object (xy), or hands within `hold` -> fetch   (1)
      (crouched at a large box the root is 0.6-0.8 m back: the fetch clips' own contact frames)
    otherwise                                                   -> locomotion (0)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from lucid_cli.llc.latent import FETCH, LOCOMOTION, RELEASE, TRANSIT, TRANSPORT


@dataclass(frozen=True)
class OracleThresholds:
    """psi's thresholds: llc.latent.oracle, whose comments in base.yaml give the values and their
    sources, and the env's own "lifted" height (sim.lift_threshold: one lift for the env's flag,
    psi, the skill metrics and the FSM baseline)."""

    near: float           # m, root-object xy distance for "near"
    lift: float           # m, object centre height above its rest height for "lifted"
    hold: float           # m, mean-hand to object-centre distance for "held"
    target_xy: float      # m, object-goal xy distance for "at target"
    transit_clear: float  # m, after placing: transit until the root is this far

    @classmethod
    def from_config(cls, oracle: dict, lift_threshold: float) -> "OracleThresholds":
        """From llc.latent.oracle (or an exported LLC's interface["oracle"]) and sim.lift_threshold."""
        return cls(lift=float(lift_threshold), **oracle)

    def to_dict(self) -> dict:
        return asdict(self)


def oracle_skill(
    root_pos: torch.Tensor,
    hands_pos: torch.Tensor,
    object_pos: torch.Tensor,
    object_rest_z: torch.Tensor,
    goal_pos: torch.Tensor,
    placed: torch.Tensor,
    thresholds: OracleThresholds,
    prev_object_pos: torch.Tensor | None = None,
    has_prev: torch.Tensor | None = None,
) -> torch.Tensor:
    """Skill index (B,) long in 0..4 for a batch of states, world frame, metres.

    root_pos (B, 3); hands_pos (B, 2, 3) (left, right) or (B, 3) already averaged;
    object_pos (B, 3) centre of the active object; object_rest_z (B,) its centre height when
    resting where it started; goal_pos (B, 3); placed (B,) bool, the active object is placed;
    prev_object_pos (B, 3) and has_prev (B,) bool: the last placed object of a chain, if any.
    """
    hands = hands_pos.mean(dim=-2) if hands_pos.dim() == 3 else hands_pos
    root_obj_xy = (root_pos[:, :2] - object_pos[:, :2]).norm(dim=-1)
    lifted = (object_pos[:, 2] - object_rest_z) > thresholds.lift
    held = (hands - object_pos).norm(dim=-1) < thresholds.hold
    at_target = (object_pos[:, :2] - goal_pos[:, :2]).norm(dim=-1) < thresholds.target_xy
    placed = placed.bool()

    skill = torch.full(root_pos.shape[:1], LOCOMOTION, dtype=torch.long, device=root_pos.device)
    skill[(root_obj_xy < thresholds.near) | held] = FETCH  # at the box: the root near, or the hands on it
    skill[lifted & held] = TRANSPORT
    skill[at_target] = RELEASE
    skill[placed] = LOCOMOTION
    skill[placed & (root_obj_xy < thresholds.transit_clear)] = TRANSIT
    if prev_object_pos is not None and has_prev is not None:
        root_prev_xy = (root_pos[:, :2] - prev_object_pos[:, :2]).norm(dim=-1)
        retreating = has_prev.bool() & (root_prev_xy < thresholds.transit_clear) & (skill == LOCOMOTION)
        skill[retreating] = TRANSIT
    return skill
