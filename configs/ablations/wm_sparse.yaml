# Paper Table 3: LUCID (world-model HLC), sparse reward.
hlc: {algo: wm}
macro: {reward: sparse}
