# The paper's settings on the warp backend (GPU): base.yaml already holds the paper's values.
sim:
  backend: warp
run:
  device: cuda
