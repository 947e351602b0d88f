# `tslip sweep`: the numerical ground truth and the three approximations over a grid.
defaults:
  - _self_               # first, so that a grid may also set its neutral angle (fig6_6)
  - model: embedded
  - integrator: default
  - grid: ci

neutral:
  definition: symmetric  # symmetric: theta_v,lo = -theta_v,td (NOTES §3); fixed: fixed_deg
  fixed_deg: 113.0
validity:                # exclusion rules of section 6.1
  min_apex_z: 1.0        # m
  max_compression: 0.25  # of r0v
  allow_pull_at_touchdown: false  # true: keep strides whose template leg pulls at touchdown
n_jobs: 1
chunk_size: 20000        # points per Parquet file, rounded up to whole alpha_rel blocks
out: results/sweep
backend: loky            # loky (this machine) or dask
scheduler: local         # with backend=dask: local (a LocalCluster) or tcp://HOST:PORT
