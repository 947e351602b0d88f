# `tslip mass-sweep`: the valid fraction of a Table 6.1 subgrid against the body mass.
# Under the radial embedding the motion depends on m only through omega0^2 = k_v/m, so this
# shows which k_v/m the thesis' 71 % valid would need (the report's reproducibility section).
defaults:
  - _self_
  - model: embedded
  - integrator: default
  - grid: mass           # conf/grid/mass.yaml: 34,300 points per mass
  - validity: thesis     # the store's own status column; the report recomputes any reading
  - approximation: default

masses: {values: [8.0, 10.0, 15.0, 20.0, 30.0, 40.0, 60.0, 80.0]}  # kg; J scales with m
neutral:
  definition: symmetric
  fixed_deg: 113.0
n_jobs: 1
chunk_size: 20000
max_points: 50000000
out: results/mass_sweep
