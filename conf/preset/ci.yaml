# A CI-sized reproduction (<= 8 minutes on 2 cores, JIT compilation included).
name: ci
n_jobs: 2
stages:                       # Hydra overrides of each stage's own config
  sweep: [grid=ci]
  fig6_6: [grid=fig6_6]
  fixed_points_cpp: []
  fixed_points_embedded: [model=embedded, search=embedded, search.z.step=0.1]
  simulate: []
  basin: [z.step=0.05, xd.step=0.35]
