# `tslip report`: tables and figures of a sweep run folder.
run: results/sweep     # the sweep's out=
out: null              # default: <run>/report
fig6_6_run: null       # default: <run>/../fig6_6 (tslip sweep grid=fig6_6 out=...)
