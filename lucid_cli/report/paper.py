"""The paper's reported numbers, held beside ours in every table and figure.

Values are (mean, sample std) over three evaluation seeds, SR in percent, APE in metres, Time in
seconds, copied from the LUCID paper's Tables 1-3 and the text of its Sec. 4.3 / 4.4
(also collected in shared/reference/tasks.md).
"""

from __future__ import annotations

# Paper Table 1 (general comparison). Baselines ran with handoff-reset adapters.
TABLE1: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "HumanVLA": {
        "id": {"SR1": (79.4, 0.7), "SR2": (39.8, 0.8), "APE": (0.83, 0.02), "Time": (6.1, 0.1)},
        "ood": {"SR1": (77.8, 5.6), "SR2": (37.0, 0.8), "APE": (0.77, 0.05), "Time": (6.2, 0.4)},
    },
    "InterMimic": {
        "id": {"SR1": (23.7, 4.6), "SR2": (4.7, 1.2), "APE": (2.21, 0.04), "Time": (10.4, 1.3)},
        "ood": {"SR1": (19.4, 7.3), "SR2": (3.7, 3.2), "APE": (2.11, 0.23), "Time": (11.9, 1.9)},
    },
    "TokenHSI": {
        "id": {"SR1": (69.4, 1.1), "SR2": (28.7, 1.9), "APE": (0.96, 0.15), "Time": (7.6, 0.3)},
        "ood": {"SR1": (66.1, 3.7), "SR2": (26.4, 3.5), "APE": (1.17, 0.09), "Time": (8.2, 0.2)},
    },
    "LUCID": {
        "id": {"SR1": (89.2, 0.7), "SR2": (73.4, 3.0), "APE": (0.32, 0.02), "Time": (15.4, 0.9)},
        "ood": {"SR1": (83.9, 0.8), "SR2": (68.4, 3.8), "APE": (0.52, 0.05), "Time": (18.3, 2.4)},
    },
}

# Table 1 baselines with no measured counterpart here, and why (README "What is not reproduced").
# TokenHSI is matched by our TokenHSI-style FSM over the same LLC; these two are not.
NOT_REPRODUCED = {
    "HumanVLA": "not reproduced here: a vision-language teacher-student policy, out of scope on 2 CPU cores",
    "InterMimic": "not reproduced here: needs a motion-tracking teacher trained on interaction mocap we do not have",
}

# Paper Table 2 (world-model ablation), keyed by our ablation overlay names.
TABLE2: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "mf_sparse": {"id": {"SR1": (84.8, 0.7), "SR2": (59.3, 1.3)}, "ood": {"SR1": (82.6, 0.8), "SR2": (42.8, 1.1)}},
    "mf_dense": {"id": {"SR1": (87.8, 0.6), "SR2": (61.9, 1.1)}, "ood": {"SR1": (65.0, 2.0), "SR2": (33.1, 1.2)}},
    "wm_sparse": {"id": {"SR1": (89.5, 1.0), "SR2": (73.5, 3.0)}, "ood": {"SR1": (81.9, 0.9), "SR2": (63.1, 2.7)}},
    "wm_dense": {"id": {"SR1": (90.8, 0.7), "SR2": (74.0, 1.0)}, "ood": {"SR1": (70.1, 0.9), "SR2": (50.2, 3.2)}},
}
TABLE2_LABELS = {
    "mf_sparse": "MF-HLC-sparse",
    "mf_dense": "MF-HLC-dense",
    "wm_sparse": "LUCID (sparse)",
    "wm_dense": "LUCID-dense",
    "mf_sparse_budget": "MF-HLC-sparse at LUCID's real budget",  # ours, not in the paper
}

# Paper Table 3 (latent-interface ablation).
TABLE3: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "structured": {"id": {"SR1": (87.5, 1.5), "SR2": (74.2, 2.6)}, "ood": {"SR1": (82.0, 1.5), "SR2": (66.4, 3.6)}},
    "unstructured": {"id": {"SR1": (4.8, 2.6), "SR2": (0.0, 0.0)}, "ood": {"SR1": (2.7, 1.9), "SR2": (0.0, 0.0)}},
}
TABLE3_LABELS = {"structured": "LUCID (struct)", "unstructured": "LUCID-unstruct"}

# Paper Fig. 3, as stated in its Sec. 4.3 text (approximate; the figure itself is not tabulated):
# LUCID ~56 % at SR3 and 21 % at SR5; HumanVLA 5 % at SR5; InterMimic and TokenHSI ~0 by SR4.
FIG3_TEXT_POINTS: dict[str, dict[int, float]] = {
    "LUCID": {3: 56.0, 5: 21.0},
    "HumanVLA": {5: 5.0},
    "InterMimic": {4: 0.0},
    "TokenHSI": {4: 0.0},
}

# Paper Fig. 6 / Sec. 4.4: "balanced accuracy 0.86 and 0.95" for the two interfaces, without
# saying which is which, so the pair is kept unordered; the lift counts are stated per interface.
FIG6_ACCURACIES = (0.86, 0.95)
FIG6_COMMANDS_OVER_LIFT = {"structured": 3, "unstructured": 0}
LIFT_THRESHOLD = 0.4  # sustained-lift fraction threshold of the paper's Fig. 6
