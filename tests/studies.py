"""Settings shared by the tests (not a test module): small studies that run in seconds."""

#: A control study of two controllers (lqr, deadbeat_approx) small enough for a test.
SMALL_CONTROL = [
    "controllers.deadbeat_approx_open=false", "controllers.deadbeat_numerical=false",
    "controllers.mpc=false", "convergence.starts=6", "convergence.strides=8",
    "basin.z.start=1.1", "basin.z.stop=1.5", "basin.z.step=0.2", "basin.xd.start=2.0",
    "basin.xd.stop=6.0", "basin.xd.step=2.0", "basin.strides=8", "mismatch.starts=3",
    "mismatch.strides=6", "timing.starts=1", "timing.strides=4",
    "approximation.z.values=[1.3]", "approximation.xd.values=[3.0,4.0]",
    "approximation.alpha_rel.values=[0.0]", "approximation.kv_d.values=[16000.0,20000.0]",
    "approximation.kv.values=[20000.0]"]
