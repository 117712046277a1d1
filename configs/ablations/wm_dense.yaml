# Paper Table 3: LUCID (world-model HLC), dense reward.
hlc: {algo: wm}
macro: {reward: dense}
