# Added to every ablation variant whose config is not the main DAG's (lucid_cli/evaluation/ablation.py):
# its table row reads only its own HLC, and the baselines (fsm, oracle) are the main evaluate's
# (Table 1), so its evaluate plays the `lucid` method alone, a third of the episodes.
evaluate: {methods: [lucid]}
