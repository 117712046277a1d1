"""Evaluation: the paper's metrics (SR_k, APE, Time) over per-episode records."""

from lucid_cli.evaluation.metrics import (THRESHOLD, EpisodeRecord, MeanStd, ape, completion_time, mean_std, per_seed,
                                          success_rate, summarize)

__all__ = ["THRESHOLD", "EpisodeRecord", "MeanStd", "ape", "completion_time", "mean_std", "per_seed", "success_rate", "summarize"]
