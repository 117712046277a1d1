# Paper Table 3: ASE's unstructured hypersphere latent instead of the structured one.
# The shipped controller has the structured interface, so this variant trains from scratch
# (in the demo profile that is not an equal budget: README says so).
llc:
  latent: {kind: unstructured}
  init_from: none
