# `tslip stride`: one stride or a table of strides.
defaults:
  - model: embedded
  - integrator: default
  - _self_

n_jobs: 1   # threads over the rows of a --points table (same result for any count)
