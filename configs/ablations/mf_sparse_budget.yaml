# Paper Table 2's MF-HLC-sparse at LUCID's real-sample budget: as many PPO iterations as give the
# real macro transitions LUCID's hlc_train learns from (prefill + its collection); the paper's row
# gives MF its own budget, 16x LUCID's real steps per iteration here.
hlc: {algo: mf, mf_budget: lucid}
macro: {reward: sparse}
