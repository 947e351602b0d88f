# The full reproduction: the 5.25-million-point Table 6.1 grid and every study at full size.
name: full
n_jobs: 2
stages:
  sweep: {command: sweep, overrides: [grid=table6_1]}
  fig6_6: {command: sweep, overrides: [grid=fig6_6]}
  fixed_points_cpp: {command: fixed-points, overrides: []}
  # M = 1e-3, the loosest threshold the report filters by (1e-3, 1e-4, 1e-5), over k_v 8-32
  fixed_points_embedded:
    command: fixed-points
    overrides: [model=embedded, search=embedded, threshold=1.0e-3]
  simulate: {command: simulate, overrides: []}
  basin: {command: basin, overrides: []}
  control: {command: control, overrides: [n_jobs=2]}   # issue 11: 1,000 starts, 100 x 100 basins
  mass_sweep: {command: mass-sweep, overrides: []}   # conf/grid/mass.yaml, 8-80 kg
