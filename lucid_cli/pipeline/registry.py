"""Discover stage modules and order them as a DAG.

A stage module declares NAME, VERSION, DEPENDS (upstream stage names), CONFIG (dotted config
sections that shape its output), optionally SEEDED (default True) and FILES (dotted config keys
naming files whose *content* shapes the output: their sha256 joins the key), and `run(ctx) -> metrics`.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from types import ModuleType
from typing import Callable

from lucid_cli.errors import NotBuiltError, StageError


@dataclass(frozen=True)
class Stage:
    name: str
    version: int
    depends: tuple[str, ...]
    config: tuple[str, ...]
    run: Callable
    seeded: bool = True
    files: tuple[str, ...] = ()
    doc: str = ""
    module: str = field(default="", compare=False)

    @property
    def built(self) -> bool:
        return not getattr(self.run, "not_built", False)


def not_built(name: str, issue: str) -> Callable:
    """A `run` for a declared stage whose body has not been written: it refuses, clearly."""

    def run(ctx):
        raise NotBuiltError(f"stage {name} is not built yet (arrives with {issue}); the stages before it are built and cached")

    run.not_built = True  # type: ignore[attr-defined]
    run.issue = issue  # type: ignore[attr-defined]
    return run


def _stage_from_module(mod: ModuleType) -> Stage:
    missing = [a for a in ("NAME", "VERSION", "DEPENDS", "CONFIG", "run") if not hasattr(mod, a)]
    if missing:
        raise StageError(f"stage module {mod.__name__} lacks {', '.join(missing)}")
    return Stage(
        name=mod.NAME,
        version=int(mod.VERSION),
        depends=tuple(mod.DEPENDS),
        config=tuple(mod.CONFIG),
        run=mod.run,
        seeded=bool(getattr(mod, "SEEDED", True)),
        files=tuple(getattr(mod, "FILES", ())),
        doc=(mod.__doc__ or "").strip().splitlines()[0] if mod.__doc__ else "",
        module=mod.__name__,
    )


class Registry:
    """All stages of one package (the real `stages`, or a test package), in topological order."""

    def __init__(self, stages: list[Stage]):
        self.stages: dict[str, Stage] = {}
        for s in stages:
            if s.name in self.stages:
                raise StageError(f"two stage modules declare NAME {s.name!r}")
            self.stages[s.name] = s
        for s in stages:
            for d in s.depends:
                if d not in self.stages:
                    raise StageError(f"stage {s.name} depends on unknown stage {d!r}")
        self.order = self._toposort()

    @classmethod
    def discover(cls, package: str = "stages") -> "Registry":
        pkg = importlib.import_module(package)
        mods = [
            importlib.import_module(f"{package}.{m.name}")
            for m in pkgutil.iter_modules(pkg.__path__)
            if not m.name.startswith("_")
        ]
        return cls([_stage_from_module(m) for m in mods])

    def _toposort(self) -> list[str]:
        order: list[str] = []
        state: dict[str, int] = {}  # 1 visiting, 2 done

        def visit(n: str, trail: tuple[str, ...]):
            if state.get(n) == 2:
                return
            if state.get(n) == 1:
                raise StageError(f"stage dependency cycle: {' -> '.join(trail + (n,))}")
            state[n] = 1
            for d in self.stages[n].depends:
                visit(d, trail + (n,))
            state[n] = 2
            order.append(n)

        # Visit in declaration-independent, stable order so the plan is deterministic.
        for n in sorted(self.stages):
            visit(n, ())
        return order

    def get(self, name: str) -> Stage:
        if name not in self.stages:
            import difflib

            close = difflib.get_close_matches(name, list(self.stages), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise StageError(f"unknown stage {name!r}{hint} (stages: {', '.join(self.order)})")
        return self.stages[name]

    def upstream(self, name: str) -> list[str]:
        """`name` and everything it needs, in topological order."""
        need: set[str] = set()
        todo = [self.get(name).name]
        while todo:
            n = todo.pop()
            if n not in need:
                need.add(n)
                todo.extend(self.stages[n].depends)
        return [n for n in self.order if n in need]

    def downstream(self, name: str) -> list[str]:
        out = {name}
        for n in self.order:
            if any(d in out for d in self.stages[n].depends):
                out.add(n)
        return [n for n in self.order if n in out]
