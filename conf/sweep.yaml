# `tslip sweep`: the numerical ground truth and the three approximations over a grid.
defaults:
  - _self_               # first, so that a grid may also set its neutral angle (fig6_6)
  - model: embedded
  - integrator: default
  - grid: ci
  - validity: thesis     # or physical (conf/validity/)
  - approximation: default

neutral:
  definition: symmetric  # symmetric: theta_v,lo = -theta_v,td (NOTES §3); fixed: fixed_deg
  fixed_deg: 113.0
n_jobs: 1
chunk_size: 20000        # points per Parquet file, rounded up to whole alpha_rel blocks
max_points: 50000000      # refuse a larger grid (its count is known before it is made)
out: results/sweep
backend: loky            # loky (this machine) or dask
scheduler: local         # with backend=dask: local (a LocalCluster) or tcp://HOST:PORT
