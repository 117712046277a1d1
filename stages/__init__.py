"""One module per DAG stage: what it needs, what it makes, and the call into lucid_cli."""
