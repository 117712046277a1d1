# Paper Table 3: model-free HLC, sparse reward.
hlc: {algo: mf}
macro: {reward: sparse}
