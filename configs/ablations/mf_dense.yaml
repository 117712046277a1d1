# Paper Table 3: model-free HLC, dense reward.
hlc: {algo: mf}
macro: {reward: dense}
