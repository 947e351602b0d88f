# A CI-sized reproduction (about a minute on 2 cores once the kernels are compiled).
# Each stage runs one command with its own config and these Hydra overrides, into
# results/<name>/<stage>; the report reads the stages by name.
name: ci
n_jobs: 2
stages:
  sweep: {command: sweep, overrides: [grid=ci]}
  fig6_6: {command: sweep, overrides: [grid=fig6_6]}
  fixed_points_cpp: {command: fixed-points, overrides: []}
  fixed_points_embedded:
    command: fixed-points
    overrides: [model=embedded, search=embedded, search.z.step=0.1, search.kv.step=12,
                threshold=1.0e-3]
  simulate: {command: simulate, overrides: []}
  basin: {command: basin, overrides: [z.step=0.05, xd.step=0.35]}
  control:           # the embedded controllers beside the LQR (issue 11), a small version
    command: control
    overrides: [convergence.starts=50, basin.z.step=0.1, basin.xd.step=0.7, mismatch.starts=20,
                timing.starts=2, timing.strides=10]
  mass_sweep:   # the ci grid's 3,150 points at four masses
    command: mass-sweep
    overrides: [grid.z.step=0.975, grid.theta.step=10, grid.kv.step=12,
                "masses.values=[10.0,20.0,40.0,80.0]"]
