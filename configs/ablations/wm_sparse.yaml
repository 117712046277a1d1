# Paper Table 2: LUCID (world-model HLC), sparse reward.
hlc: {algo: wm}
macro: {reward: sparse}
