"""The pipeline engine: stage registry, DAG, artifact keys, the store, locks, executors."""

from lucid_cli.pipeline.engine import Engine, StageStatus
from lucid_cli.pipeline.registry import Registry, Stage, not_built
from lucid_cli.pipeline.store import Artifact, Store

__all__ = ["Artifact", "Engine", "Registry", "Stage", "StageStatus", "Store", "not_built"]
