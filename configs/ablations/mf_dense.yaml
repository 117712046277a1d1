# Paper Table 2: model-free HLC, dense reward.
hlc: {algo: mf}
macro: {reward: dense}
