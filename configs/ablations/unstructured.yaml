# Paper Table 4: ASE's unstructured hypersphere latent instead of the structured one.
llc:
  latent: {kind: unstructured}
