"""What a stage body receives: its config view, its inputs, and where to write."""

from __future__ import annotations

import copy
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from lucid_cli.config import flatten, get_path
from lucid_cli.errors import ConfigError
from lucid_cli.pipeline.store import Artifact


class ConfigView(dict):
    """A stage's config: only its declared sections. Reading one it did not declare is one line
    naming the section and the fix (an undeclared knob would change the output but not the key)."""

    def __init__(self, *args, stage: str = "", prefix: str = "", **kwargs):
        super().__init__(*args, **kwargs)
        self.stage, self.prefix = stage, prefix

    def __missing__(self, key):
        path = f"{self.prefix}{key}"
        raise ConfigError(f"stage {self.stage or '?'} reads config section {path!r}, which its CONFIG does not declare; "
                          f"add {path!r} to CONFIG in stages/{self.stage or '<stage>'}.py (it then joins the stage's key)")


def config_view(cfg: dict, paths: Iterable[str], stage: str = "") -> dict:
    """Only the declared sections (plus seed, profile and the untracked `run` knobs): a stage
    cannot read a knob its key does not cover."""
    view = ConfigView({k: copy.deepcopy(cfg[k]) for k in ("seed", "profile", "run") if k in cfg}, stage=stage)
    for path in paths:
        node = view
        parts = path.split(".")
        for i, p in enumerate(parts[:-1]):
            if p not in node:
                node[p] = ConfigView(stage=stage, prefix=".".join(parts[:i + 1]) + ".")
            node = node[p]
        node[parts[-1]] = copy.deepcopy(get_path(cfg, path))
    return view


@contextmanager
def _plain_progress(console: Console, label: str, total: int, every_s: float, clock=time.monotonic) -> Iterator[callable]:
    """Progress for logs: `label done/total (rate/min, ETA) info` at most every `every_s` seconds."""
    t0 = last = clock()
    state = {"done": 0}

    def advance(n: int = 1, info: str = "") -> None:
        nonlocal last
        state["done"] += n
        now = clock()
        if now - last < every_s and state["done"] < total:
            return
        last = now
        done, rate = state["done"], state["done"] / max(now - t0, 1e-9)
        eta = (total - done) / rate if rate > 0 else float("inf")
        eta_s = "?" if eta == float("inf") else time.strftime("%H:%M:%S", time.gmtime(min(eta, 359999)))
        console.print(f"  {label} {done}/{total} ({rate * 60:.1f}/min, ETA {eta_s}) {info}".rstrip(), highlight=False)

    yield advance


@dataclass
class Context:
    stage: str
    key: str
    cfg: dict
    out: Path
    work: Path
    inputs: dict[str, Artifact]
    profile: str
    seed: int
    console: Console = field(default_factory=Console)
    # how a body maps independent work (evaluation shards): in order here, as Ray tasks in a
    # Ray worker; results come back in the items' order either way
    parallel_map: Callable = map

    def section(self, path: str):
        return get_path(self.cfg, path)

    def tensorboard(self):
        """A TensorBoard writer into the artifact's tb/ folder (not the work folder, which is
        deleted on commit: the curves stay with what they describe; `lucid tb` opens them).
        Tags are namespaced by the caller (llc/, wm/, hlc/, sim/). None without tensorboard."""
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # a dependency; a broken install should not stop training
            return None
        return SummaryWriter(str(Path(self.out) / "tb"))

    def close_tensorboard(self, writer, metrics: dict) -> None:
        """Write the stage's hparams (its declared config's scalar knobs beside its numeric final
        metrics, TensorBoard's HPARAMS tab) and close the writer."""
        if writer is None:
            return
        hparams = {k: v for k, v in flatten({k: v for k, v in self.cfg.items() if k != "run"}).items()
                   if isinstance(v, (bool, int, float, str))}
        final = {f"final/{k}": float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
        writer.add_hparams(hparams, final, run_name="hparams")  # its own run (a subfolder) beside the curves
        writer.close()

    @contextmanager
    def progress(self, total: int, description: str) -> Iterator[callable]:
        """A rich progress bar with rate and ETA; yields `advance(n=1, info="")`. Without a
        terminal (piped, nohup), a plain line every run.progress_every_s seconds instead."""
        run = self.cfg.get("run", {})
        if run.get("progress", True) and not self.console.is_terminal:
            with _plain_progress(self.console, f"{self.stage} {description}", total, float(run.get("progress_every_s", 60))) as advance:
                yield advance
            return
        bar = Progress(
            TextColumn(f"  [cyan]{self.stage}[/] {description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=self.console,
            transient=False,
            disable=not self.cfg.get("run", {}).get("progress", True),
        )
        with bar:
            task = bar.add_task(description, total=total, info="")

            def advance(n: int = 1, info: str = "") -> None:
                bar.update(task, advance=n, info=info)

            yield advance
