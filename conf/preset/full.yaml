# The full reproduction: the 5.25-million-point Table 6.1 grid and every study at full size.
name: full
n_jobs: 2
stages:
  sweep: [grid=table6_1]
  fig6_6: [grid=fig6_6]
  fixed_points_cpp: []
  fixed_points_embedded: [model=embedded, search=embedded]
  simulate: []
  basin: []
