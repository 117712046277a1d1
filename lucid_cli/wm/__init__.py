"""The macro-dynamics world model (paper Eq. 5-6), its replay buffer and its held-out evaluation."""

from lucid_cli.wm.buffer import FIELDS, MacroBuffer
from lucid_cli.wm.mcap_log import read_mcap_counts, write_mcap
from lucid_cli.wm.eval import evaluate_wm
from lucid_cli.wm.losses import WMTrainer, fit, wm_loss
from lucid_cli.nets import RunningNorm, mlp
from lucid_cli.wm.model import WorldModel, encode_action

__all__ = ["FIELDS", "MacroBuffer", "RunningNorm", "WMTrainer", "WorldModel", "encode_action", "evaluate_wm", "fit", "mlp", "read_mcap_counts", "wm_loss", "write_mcap"]
