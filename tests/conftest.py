import os
import sys
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"
sys.path.insert(0, str(FIXTURES))
os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")


@pytest.fixture
def fixture_dag(tmp_path, monkeypatch):
    """The CLI pointed at the test-only DAG a -> b -> c (-> d, not built) and a fresh store."""
    store = tmp_path / "artifacts"
    log = tmp_path / "runs.log"
    monkeypatch.setenv("LUCID_STORE", str(store))
    monkeypatch.setenv("LUCID_STAGES", "fixture_stages")
    monkeypatch.setenv("LUCID_CONFIGS", str(FIXTURES / "configs"))
    monkeypatch.setenv("LUCID_TEST_LOG", str(log))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(FIXTURES), os.environ.get("PYTHONPATH", "")]))

    class Dag:
        root = store
        def runs(self) -> list[str]:
            return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []
    return Dag()


@pytest.fixture(autouse=True)
def _torch_threads_as_the_engine_runs_stages():
    """Tests call stage logic directly, outside the engine: give them the engine's default
    run.torch_threads (1), which is also what keeps small nets fast on 2 shared cores."""
    from lucid_cli.threads import torch_threads

    with torch_threads(1):
        yield
