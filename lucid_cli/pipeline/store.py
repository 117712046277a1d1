"""The content-addressed artifact store.

    <root>/<stage>/<key>/manifest.json + files   a finished artifact
    <root>/<stage>/.tmp-<uuid>/                  being written; renamed into place on success
    <root>/<stage>/.work-<key>/                  checkpoints of a long stage (resumable)
    <root>/<stage>/.lock-<key>                   per-key lock (flock)
    <root>/refs/<profile>/<stage>                the key of the last run of that profile
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from lucid_cli.errors import ArtifactError

MANIFEST = "manifest.json"
OWNER = ".owner-pid"


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def file_table(folder: Path) -> dict[str, dict]:
    """sha256 and size of every file under `folder` except the manifest, by relative path."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name not in (MANIFEST, OWNER):
            out[p.relative_to(folder).as_posix()] = {"sha256": sha256_file(p), "size": p.stat().st_size}
    return out


@dataclass
class Artifact:
    stage: str
    key: str
    path: Path
    manifest: dict

    def file(self, name: str) -> Path:
        """Path of one of the artifact's files; refuses names the manifest does not list."""
        if name not in self.manifest["files"]:
            raise ArtifactError(f"artifact {self.stage}/{self.key[:12]} has no file {name!r}")
        return self.path / name

    @property
    def metrics(self) -> dict:
        return self.manifest.get("metrics", {})

    def problems(self, full: bool = False) -> list[str]:
        """What is wrong on disk: missing files, wrong sizes, and with `full` wrong hashes."""
        bad = []
        for name, meta in self.manifest["files"].items():
            p = self.path / name
            if not p.is_file():
                bad.append(f"{name} is missing")
            elif p.stat().st_size != meta["size"]:
                bad.append(f"{name} has {p.stat().st_size} bytes, manifest says {meta['size']}")
            elif full and sha256_file(p) != meta["sha256"]:
                bad.append(f"{name} content differs from its recorded sha256")
        return bad


class Store:
    def __init__(self, root: Path | str):
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise ArtifactError(f"store {self.root} is a file, not a folder; point LUCID_STORE at a folder")

    # -- paths ---------------------------------------------------------------------------
    def dir(self, stage: str, key: str) -> Path:
        return self.root / stage / key

    def work_dir(self, stage: str, key: str) -> Path:
        return self.root / stage / f".work-{key}"

    def ref_path(self, profile: str, stage: str) -> Path:
        return self.root / "refs" / profile / stage

    # -- reading -------------------------------------------------------------------------
    def has(self, stage: str, key: str) -> bool:
        return (self.dir(stage, key) / MANIFEST).is_file()

    def read_manifest(self, stage: str, key: str) -> dict:
        """The manifest of a finished artifact, refused unless it has the shape commit writes
        (a mapping whose `files` maps names to {size: int, sha256: str})."""
        mpath = self.dir(stage, key) / MANIFEST
        if not mpath.is_file():
            raise ArtifactError(f"artifact {stage}/{key[:12]} does not exist; run `lucid run --stage {stage}`")
        try:
            manifest = json.loads(mpath.read_text())
            files = manifest["files"]
            ok = isinstance(files, dict) and all(
                isinstance(m, dict) and isinstance(m.get("size"), int) and isinstance(m.get("sha256"), str) for m in files.values())
        except (ValueError, KeyError, TypeError):  # undecodable bytes, bad JSON, not a mapping
            ok = False
        if not ok:
            raise ArtifactError(f"artifact {stage}/{key[:12]} has a corrupt manifest; rebuild it with "
                                f"`lucid run --stage {stage} --force`")
        return manifest

    def load(self, stage: str, key: str, verify: bool = False) -> Artifact:
        """Open a finished artifact; a damaged one is named and refused, never used."""
        path = self.dir(stage, key)
        manifest = self.read_manifest(stage, key)
        art = Artifact(stage, key, path, manifest)
        bad = art.problems(full=verify)
        if bad:
            raise ArtifactError(
                f"artifact {stage}/{key[:12]} is corrupt ({bad[0]}); rebuild it with "
                f"`lucid run --stage {stage} --force`"
            )
        return art

    def keys(self, stage: str) -> list[str]:
        d = self.root / stage
        if not d.is_dir():
            return []
        return sorted(p.name for p in d.iterdir() if not p.name.startswith(".") and (p / MANIFEST).is_file())

    def headless(self, stage: str) -> list[Path]:
        """Artifact folders whose manifest.json is gone: not artifacts any more, and never used."""
        d = self.root / stage
        if not d.is_dir():
            return []
        return sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith(".") and not (p / MANIFEST).is_file())

    def stages(self) -> list[str]:
        if not self.root.is_dir():
            return []
        return sorted(p.name for p in self.root.iterdir() if p.is_dir() and p.name not in ("refs", "roots"))

    def find(self, prefix: str) -> Artifact:
        """An artifact by key prefix across all stages."""
        hits = [(s, k) for s in self.stages() for k in self.keys(s) if k.startswith(prefix)]
        if not hits:
            raise ArtifactError(f"no artifact key starts with {prefix!r}; `lucid status` lists keys")
        if len(hits) > 1:
            raise ArtifactError(f"key prefix {prefix!r} is ambiguous ({len(hits)} artifacts); give more characters")
        return self.load(*hits[0])

    def get_ref(self, profile: str, stage: str) -> str | None:
        p = self.ref_path(profile, stage)
        return p.read_text().strip() if p.is_file() else None

    def set_ref(self, profile: str, stage: str, key: str) -> None:
        self._point(self.ref_path(profile, stage), key)

    def set_root(self, run: str, stage: str, key: str) -> None:
        """Record that the run `run` (a digest of its whole config) uses this artifact: `clean`
        keeps every artifact some run's roots name, not only each profile's latest."""
        self._point(self.root / "roots" / run / stage, key)

    def _point(self, p: Path, key: str) -> None:
        """Write a pointer file atomically; an unchanged one is not rewritten, so a fully cached
        run writes nothing (and works on a read-only store)."""
        if p.is_file() and p.read_text().strip() == key:
            return
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(f".{p.name}.{uuid.uuid4().hex}")
            tmp.write_text(key + "\n")
            os.replace(tmp, p)
        except OSError as e:
            raise ArtifactError(f"store {self.root} is not writable ({e.strerror}); "
                                f"fix its permissions or point LUCID_STORE elsewhere") from None

    def roots(self) -> dict[tuple[str, str], tuple[str, float]]:
        """{(run, stage): (key, when the run first used it)} over every recorded run."""
        out = {}
        for p in (self.root / "roots").glob("*/*"):
            if p.is_file() and not p.name.startswith("."):
                out[(p.parent.name, p.name)] = (p.read_text().strip(), p.stat().st_mtime)
        return out

    def stale_runs(self, older_than_s: float | None = None, keep_last: int | None = None) -> list[str]:
        """Runs whose roots a retention policy drops: last used more than `older_than_s` seconds
        ago, or not among the `keep_last` most recently used runs."""
        now, newest = time.time(), {}
        for (run, _), (_, t) in self.roots().items():
            newest[run] = max(newest.get(run, 0.0), t)
        by_age = sorted(newest, key=newest.get, reverse=True)
        drop = set()
        if older_than_s is not None:
            drop |= {r for r in by_age if now - newest[r] > older_than_s}
        if keep_last is not None:
            drop |= set(by_age[max(keep_last, 0):])
        return sorted(drop)

    def forget_runs(self, runs: list[str]) -> None:
        """Drop the roots of these runs (see stale_runs); their artifacts stay until `clean`."""
        for run in runs:
            shutil.rmtree(self.root / "roots" / run, ignore_errors=True)

    def all_refs(self) -> dict[tuple[str, str], str]:
        out = {}
        refs = self.root / "refs"
        if refs.is_dir():
            for p in refs.glob("*/*"):
                if p.is_file() and not p.name.startswith("."):
                    out[(p.parent.name, p.name)] = p.read_text().strip()
        return out

    # -- writing -------------------------------------------------------------------------
    @contextmanager
    def lock(self, stage: str, key: str, on_wait=None) -> Iterator[None]:
        """Exclusive per-key lock across processes; calls `on_wait()` once if it must wait."""
        d = self.root / stage
        d.mkdir(parents=True, exist_ok=True)
        with open(d / f".lock-{key}", "a+") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if on_wait:
                    on_wait()
                fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def new_tmp(self, stage: str) -> Path:
        p = self.root / stage / f".tmp-{uuid.uuid4().hex}"
        p.mkdir(parents=True)
        (p / OWNER).write_text(f"{os.getpid()}\n")  # lets `clean` tell live writes from crashed ones
        return p

    def commit(self, tmp: Path, stage: str, key: str, manifest: dict) -> Artifact:
        """Hash the files, write the manifest, and rename the folder into place atomically."""
        (tmp / OWNER).unlink(missing_ok=True)
        manifest = dict(manifest, files=file_table(tmp))
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        final = self.dir(stage, key)
        if final.exists():  # a forced rebuild replaces the old artifact
            trash = final.with_name(f".trash-{uuid.uuid4().hex}")
            os.rename(final, trash)
            os.rename(tmp, final)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(tmp, final)
        return Artifact(stage, key, final, manifest)

    def garbage(self, forget: tuple[str, ...] | list[str] = ()) -> list[tuple[Path, str]]:
        """(path, why) of everything `clean` removes: artifacts no ref and no run's roots name
        (leaving out the roots of the runs in `forget`), leftover temp folders of crashed (not
        live) writes, headless folders, work folders of finished keys, and lock files nobody holds
        of finished keys. A running build has rooted its inputs before it starts, so they stay."""
        referenced = {(s, k) for (_, s), k in self.all_refs().items()}
        referenced |= {(s, k) for (r, s), (k, _) in self.roots().items() if r not in set(forget)}
        out = []
        for s in self.stages():
            for k in self.keys(s):
                if (s, k) not in referenced:
                    out.append((self.dir(s, k), "no profile's latest ref and no recorded run uses it"))
            for p in sorted((self.root / s).glob(".t*-*")):  # .tmp-* and .trash-*
                if not _writer_alive(p):
                    out.append((p, "left by a write whose process is gone"))
            out.extend((p, "its manifest.json is gone") for p in self.headless(s))
            # a work folder outlives its artifact only if a run died between commit and cleanup;
            # the work folders of unfinished keys are resume points and stay
            for p in sorted((self.root / s).glob(".work-*")):
                if self.has(s, p.name[len(".work-"):]):
                    out.append((p, "resume point of an artifact that is finished"))
            for p in sorted((self.root / s).glob(".lock-*")):
                if self.has(s, p.name[len(".lock-"):]) and not _lock_held(p):
                    out.append((p, "lock of a finished artifact that no process holds"))
        return out


def _lock_held(path: Path) -> bool:
    """Whether some process holds the flock on this lock file (we only probe, never keep it)."""
    try:
        with open(path, "a+") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
            return False
    except OSError:
        return False


def _writer_alive(tmp: Path) -> bool:
    try:
        pid = int((tmp / OWNER).read_text())
    except (OSError, ValueError):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
