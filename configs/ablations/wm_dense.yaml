# Paper Table 2: LUCID (world-model HLC), dense reward.
hlc: {algo: wm}
macro: {reward: dense}
