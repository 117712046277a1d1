# Paper Table 2: model-free HLC, sparse reward.
hlc: {algo: mf}
macro: {reward: sparse}
