"""Bad input, end to end through the command line (issue 10, section 2).

Every case runs the command line in a process of its own, in a folder of its own that holds
the input files it needs. A bad input must exit with code 2 and exactly one line on stderr that
names the offending setting, with no traceback, and nothing may be written: the folder's
tree (names, sizes and hashes) is the same after the run as before, and no out= is created.

A case's process is forked from a warm interpreter (``tests/forkserver.py``) that has already
imported the command line, so a case costs its own checks and not the interpreter's start-up.
A sample of the cases also runs as a real ``python -m tslip`` subprocess, and must give the
same exit code, the same stderr and the same (unchanged) folder.

The cases run two at a time (one fixture), and each case is then its own test, so a failure
names its case.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import queue
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = os.geteuid() == 0  # permission bits do not stop root: such cases are skipped
GOOD_ROW = {"model": "embedded", "z": "1.2301", "xd": "4.1611", "theta_deg": "0",
            "thetadot_deg": "0", "alpha_deg": "113", "kv": "", "damping": "", "kp": "",
            "kd": ""}


def csv(*rows: dict, header: list[str] | None = None) -> str:
    """A points table: ``rows`` are changes to the good row (a value None drops the column)."""
    full = [{**GOOD_ROW, **r} for r in rows] or [GOOD_ROW]
    cols = header or [c for c in GOOD_ROW if all(r.get(c, "") is not None for r in full)]
    lines = [",".join(cols)] + [",".join(str(r.get(c) or "") for c in cols) for r in full]
    return "\n".join(lines) + "\n"


def manifest(**kw) -> str:
    chunks = kw.get("chunks", [])
    return json.dumps({"kind": "sweep", "config_hash": "0" * 16, "chunks": [],
                       "complete": True,
                       "n_chunks": len(chunks) if isinstance(chunks, list) else 0, **kw})


@dataclass
class Case:
    """One bad input: the command line, the files it needs, a word the message must hold."""

    name: str
    args: list[str]
    needle: str
    files: dict[str, str | bytes | None] = field(default_factory=dict)  # None: a folder
    root_skips: bool = False  # needs permission bits that root ignores
    chmod: dict[str, int] = field(default_factory=dict)
    needs: str | None = None  # a module of an optional extra the case needs


def _missing(case: Case) -> bool:
    """Whether the optional module the case needs is not installed."""
    return case.needs is not None and importlib.util.find_spec(case.needs) is None


def single(*extra: str, z="1.2", xd="3.0", alpha="110") -> list[str]:
    """A single stride with the given options; ``extra`` comes last and may repeat one."""
    return ["stride", "--z", z, "--xd", xd, "--alpha-deg", alpha, *extra]


def batch(name: str, needle: str, content: str | bytes, *extra: str, src="in.csv",
          out="out.csv") -> Case:
    return Case(f"points-{name}", ["stride", "--points", src, "--out", out, *extra], needle,
                {src: content})


NUMBERS = {"abc": "abc", "nan": "nan", "inf": "inf", "-inf": "-inf", "huge": "1e300"}

CASES: list[Case] = []
add = CASES.append

# --- tslip stride, one stride ----------------------------------------------------------------
for opt, labels in [("--z", "abc nan huge"), ("--xd", "-inf huge"),
                    ("--theta-deg", "abc"), ("--thetadot-deg", "nan"),
                    ("--alpha-deg", "abc -inf"), ("--kv", "nan inf"),
                    ("--damping", "inf"), ("--kp", "nan"), ("--kd", "huge")]:
    for label in labels.split():
        needle = opt if label == "abc" else opt.lstrip("-").split("-deg")[0].replace("-", "")
        add(Case(f"stride{opt}={label}", single(opt, NUMBERS[label]), needle))
for opt, value, needle in [
    ("--z", "0.5", "touchdown height"), ("--z", "1e10", "z"),
    ("--xd", "1e10", "xd"), ("--theta-deg", "90", "theta"),
    ("--thetadot-deg", "1e10", "thetadot"), ("--alpha-deg", "0", "alpha"),
    ("--alpha-deg", "180", "alpha"), ("--kv", "0", "kv"),
    ("--kv", "1e20", "kv"), ("--kd", "-5", "kd"),
    ("--model", "bogus", "--model"),
]:
    add(Case(f"stride{opt}={value}", single(opt, value), needle))
for override, needle in [
    ("model.g=1e20", "model.g"), ("model.g=-9.8", "model.g"), ("model.m=0", "model.m"),
    ("model.m=1e-300", "model.m"), ("model.J=1e-300", "model.J"), ("model.r0=0.05", "model.r0"),
    ("model.name=foo", "model.name"), ("model=foo", "model"), ("+foo=1", "foo"),
    ("model.foo=1", "model.foo"), ("integrator.rtol=abc", "integrator.rtol"),
    ("integrator.t_max=inf", "integrator.t_max"), ("integrator=nosuch", "integrator"),
    ("model=null", "model"), ("foo", "foo"),
]:
    add(Case(f"stride-{override}", single(override), needle))
add(Case("stride-no-alpha", ["stride", "--z", "1.2", "--xd", "3"], "alpha-deg"))
add(Case("stride-cpp-kv", single("--model", "cpp", "--kv", "9000"), "--kv"))
add(Case("stride-unknown-option", single("--bogus", "1"), "--bogus"))
add(Case("stride-out-without-points", single("--out", "x.csv"), "--out"))

# --- tslip stride --points -------------------------------------------------------------------
GOOD = csv()
for name, needle, content in [
    ("missing-column", "kd", csv({"kd": None})),
    ("no-rows", "no rows", ",".join(GOOD_ROW) + "\n"),
    ("empty-file", "in.csv", ""),
    ("binary", "in.csv", b"\x00\xff\x00PK\x03\x04" * 20),
    ("duplicate-column", "repeats", ",".join([*GOOD_ROW, "z"]) + "\n"
     + ",".join([*GOOD_ROW.values(), "1.3"]) + "\n"),
    ("z-text", "z", csv({}, {"z": "high"})),
    ("z-missing", "z", csv({"z": ""})),
    ("z-nan", "z", csv({}, {"z": "nan"})),
    ("z-huge", "z", csv({"z": "1e10"})),
    ("z-low", "touchdown height", csv({}, {}, {"z": "0.5"})),
    ("xd-huge", "xd", csv({"xd": "1e10"})),
    ("theta-90", "theta", csv({"theta_deg": "90"})),
    ("thetadot-huge", "thetadot", csv({"thetadot_deg": "1e12"})),
    ("alpha-200", "alpha", csv({"alpha_deg": "200"})),
    ("alpha-text", "alpha", csv({"alpha_deg": "x"})),
    ("model-unknown", "model", csv({"model": "slip"})),
    ("kv-on-cpp", "kv", csv({"model": "cpp", "kv": "15000"})),
    ("kv-huge", "kv", csv({"kv": "1e20"})),
    ("kv-text", "kv", csv({"kv": "stiff"})),
    ("damping-inf", "damping", csv({"model": "cpp", "damping": "inf"})),
    ("ragged-row", "in.csv", ",".join(GOOD_ROW) + "\nembedded,1.2\n1,2,3,4,5,6,7,8,9,10,11,12\n"),
]:
    add(batch(name, needle, content))
add(batch("row-number", "row 3", csv({}, {}, {"xd": "abc"})))
for name, value in (("zero", "0"), ("text", "abc"), ("float", "1.5"), ("huge", "1e300"),
                    ("nan", "nan"), ("inf", "inf"), ("flag", "true"), ("null", "null")):
    add(batch(f"n-jobs-{name}", "n_jobs", GOOD, f"n_jobs={value}"))
add(batch("a-result-column-in-the-input", "numerical_status",
          csv({"numerical_status": "mine"}, header=[*GOOD_ROW, "numerical_status"])))


def _parquet(**extra) -> bytes:
    """The good row as a Parquet table, with ``extra`` columns (pyarrow arrays)."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {k: [v or None] for k, v in GOOD_ROW.items()}
    for k in ("z", "xd", "theta_deg", "thetadot_deg", "alpha_deg"):
        cols[k] = [float(GOOD_ROW[k])]
    table = pa.table({**{k: pa.array(v) for k, v in cols.items()},
                      **{k: v if isinstance(v, pa.Array) else pa.array(v)
                         for k, v in extra.items()}})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def _string_view():
    import pyarrow as pa

    return pa.array(["a"], type=pa.string_view())


for label, values in (("lists", [[1, 2]]), ("bytes", [b"\x00,"]), ("struct", [{"a": 1}]),
                      ("string-view", _string_view())):
    add(batch(f"parquet-{label}-into-csv", "extra", _parquet(extra=values), src="in.parquet"))
add(batch("column-name", "alpha_deg", csv({}, {"alpha_deg": "nan"})))
add(batch("out-suffix", "--out", GOOD, out="out.txt"))
add(batch("in-suffix", "in.txt", GOOD, src="in.txt"))
add(batch("out-under-a-file", "in.csv", GOOD, out="in.csv/out.csv"))
add(batch("out-is-a-folder", "--out", GOOD, out="."))
add(Case("points-out-is-a-folder-named-csv", ["stride", "--points", "in.csv", "--out",
                                              "d.csv"], "d.csv", {"in.csv": GOOD, "d.csv": None}))
add(batch("parquet-garbage", "in.parquet", b"PAR1 not really", src="in.parquet"))


def _parquet(**columns) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(pa.table({**{k: [v] for k, v in GOOD_ROW.items()}, **columns}), sink)
    return sink.getvalue().to_pybytes()


add(batch("parquet-list-column", "z", _parquet(z=[[1.2, 1.3]]), src="in.parquet"))
add(batch("parquet-text-number", "row 1: xd", _parquet(xd=["fast"]), src="in.parquet"))
add(batch("model-override", "model.g", GOOD, "model.g=1e20"))
add(batch("unknown-override", "foo", GOOD, "+foo=1"))
add(Case("points-no-such-file", ["stride", "--points", "nope.csv", "--out", "o.csv"],
         "nope.csv"))
add(Case("points-is-a-folder", ["stride", "--points", "d", "--out", "o.csv"], "d",
         {"d": None}))
add(Case("points-without-out", ["stride", "--points", "in.csv"], "--out", {"in.csv": GOOD}))
add(Case("points-unreadable", ["stride", "--points", "in.csv", "--out", "o.csv"], "in.csv",
         {"in.csv": GOOD}, root_skips=True, chmod={"in.csv": 0o000}))

# --- tslip sweep -----------------------------------------------------------------------------
SWEEP = [
    ("+foo=1", "foo"), ("n_jobs=0", "n_jobs"),
    ("n_jobs=100000", "n_jobs"),
    ("out=", "out"), ("out=in.csv", "out"),
    ("out=/dev/null", "out"), ("out=/proc/tslip", "out"),
    ("grid.z.step=1e-9", "grid.z"), ("grid.z.step=0", "grid.z"),
    ("grid.z.stop=inf", "grid.z"),
    ("grid.z={values:[]}", "grid.z"),
    ("grid.z={values:[abc]}", "grid.z"), ("grid.z={values:[1.2,1.2]}", "grid.z"),
    ("grid.z=null", "grid.z"),
    ("grid.kv.start=0", "grid.kv"), ("grid.theta.stop=90", "grid.theta"),
    ("+grid.foo=1", "grid.foo"), ("grid=nosuch", "grid"),
    ("grid.z.step=1e-9 grid.xd.step=1e-9", "grid"), ("max_points=10", "max_points"),
    ("chunk_size=0", "chunk_size"),
    ("model=cpp", "model"), ("model.kv=abc", "model.kv"),
    ("model.g=1e20", "model.g"), ("model.r0=0.01", "model.r0"),
    ("backend=foo", "backend"), ("backend=dask scheduler=foo", "scheduler"),
    ("scheduler=", "scheduler"), ("validity=nosuch", "validity"),
    ("validity.max_compression=2", "validity.max_compression"),
    ("validity.exclude_pull_at_touchdown=maybe", "validity.exclude_pull_at_touchdown"),
    ("neutral.definition=foo", "neutral.definition"),
    ("neutral.fixed_deg=200", "neutral.fixed_deg"),
    ("approximation.touchdown_pitch=foo", "approximation.touchdown_pitch"),
    ("integrator.rtol=abc", "integrator.rtol"), ("integrator.t_max=-1", "integrator.t_max"),
    ("n_jobs=12 grid.z.step=1e-9", "grid.z"), ("out=d", "d"),
]
for words, needle in SWEEP:
    add(Case(f"sweep-{words}", ["sweep", *words.split(" "), "--no-progress"], needle,
             {"in.csv": GOOD, "d/notes.txt": "not a run"}))
# scheduler addresses the dask extra's checks refuse: nothing listens on port 1; a port out of
# range; no port; an IPv6 address without brackets; no host
for words, needle in [
    ("scheduler=tcp://127.0.0.1:1", "nothing answers at tcp://127.0.0.1:1"),
    ("scheduler=tcp://127.0.0.1:99999", "scheduler"), ("scheduler=tcp://127.0.0.1", "scheduler"),
    ("scheduler=tcp://::1:8786", "scheduler"), ("scheduler=tcp://:8786", "scheduler"),
]:
    add(Case(f"sweep-dask-{words}", ["sweep", "backend=dask", words, "--no-progress"], needle,
             needs="distributed"))
add(Case("sweep-out-read-only", ["sweep", "out=ro/run"], "ro", {"ro": None}, root_skips=True,
         chmod={"ro": 0o555}))
add(Case("sweep-other-config", ["sweep", "out=run", "grid=smoke"], "run",
         {"run/manifest.json": manifest(config_hash="f" * 16)}))
add(Case("sweep-bad-manifest", ["sweep", "out=run"], "manifest",
         {"run/manifest.json": "{not json"}))
add(Case("sweep-bad-option", ["sweep", "--bogus"], "--bogus"))

# --- tslip fixed-points ----------------------------------------------------------------------
FIXED = [
    ("threshold=abc", "threshold"), ("threshold=0", "threshold"),
    ("threshold=nan", "threshold"),
    ("jacobian.rtol=abc", "jacobian.rtol"),
    ("jacobian.step=0", "jacobian.step"), ("jacobian.atol=inf", "jacobian.atol"),
    ("+jacobian.foo=1", "jacobian.foo"),
    ("search.z.step=1e-9", "search.z"), ("search.xd.start=8", "search.xd"),
    ("search.alpha_deg={values:[80]}", "search.alpha_deg"),
    ("search.theta_deg={values:[nan]}", "search.theta_deg"),
    ("search.kv={values:[0]}", "search.kv"), ("search=nosuch", "search"),
    ("gait.lqr.R=-1", "gait.lqr.R"), ("gait.lqr.Q=[1]", "gait.lqr.Q"),
    ("gait.pd.kp=abc", "gait.pd.kp"),
    ("gait.fixed_point.alpha_deg=200", "gait.fixed_point.alpha_deg"),
    ("gait.linearization.step_x=0", "gait.linearization.step_x"),
    ("n_jobs=0", "n_jobs"), ("n_jobs=true", "n_jobs"), ("out=", "out"), ("out=null", "out"),
    ("out=in.csv", "out"), ("+foo=1", "foo"), ("model=nosuch", "model"),
    ("model.d_hip=2", "model"), ("model.kp=-1", "model.kp"),
    ("integrator.atol=0", "integrator.atol"),
    ("search.z.step=0.001 search.xd.step=0.001", "strides"),
]
for words, needle in FIXED:
    add(Case(f"fixed-points-{words}", ["fixed-points", *words.split(" "), "--no-progress"],
             needle, {"in.csv": GOOD}))

# --- tslip simulate --------------------------------------------------------------------------
SIMULATE = [
    ("x0.z=abc", "x0.z"), ("x0.z=0.5", "touchdown height"), ("x0.z=nan", "x0.z"),
    ("x0.xd=inf", "x0.xd"), ("x0.xd=1e10", "x0.xd"),
    ("x0.theta_deg=90", "x0.theta_deg"), ("x0.thetadot_deg=1e10", "x0.thetadot_deg"),
    ("+x0.foo=1", "x0.foo"), ("strides=0", "strides"), ("strides=abc", "strides"),
    ("strides=null", "strides"), ("duration=5", "duration"),
    ("strides=null duration=inf", "duration"), ("strides=null duration=-1", "duration"),
    ("strides=1e9", "strides"),
    ("gait.fixed_point.alpha_deg=200", "gait.fixed_point.alpha_deg"),
    ("gait.lqr.R=abc", "gait.lqr.R"),
    ("gait.linearization.step_x=0", "gait.linearization.step_x"), ("gait=nosuch", "gait"),
    ("out=", "out"), ("out=null", "out"), ("out=in.csv", "out"),
    ("+foo=1", "foo"), ("model.J=0", "model.J"), ("model.g=1e20", "model.g"),
]
for words, needle in SIMULATE:
    add(Case(f"simulate-{words}", ["simulate", *words.split(" ")], needle, {"in.csv": GOOD}))

# --- tslip basin -----------------------------------------------------------------------------
BASIN = [
    ("cases.a=[abc,0]", "cases.a"), ("duration=inf", "duration"), ("cases.a=[nan,0]", "cases.a"),
    ("cases.a=[0,inf]", "cases.a"), ("examples=abc", "examples"),
    ("examples=1000", "examples"), ("cases.a=[90,0]", "cases"), ("cases.a=[1,2,3]", "cases.a"),
    ("cases.a=null cases.b=null cases.c=null", "cases"),
    ("+cases.d=[0,0]", "cases.d"), ("z.step=0", "z"), ("z.step=1e-9", "z"),
    ("xd.start=5 xd.stop=1", "xd"), ("xd={values:[]}", "xd"), ("tolerance=0", "tolerance"),
    ("tolerance=1", "tolerance"), ("duration=0", "duration"),
    ("duration=1e9", "duration"), ("n_jobs=abc", "n_jobs"),
    ("n_jobs=true", "n_jobs"), ("out=", "out"), ("out=null", "out"), ("out=in.csv", "out"),
    ("gait.lqr.R=abc", "gait.lqr.R"), ("model.k=0", "model.k"), ("+foo=1", "foo"),
    ("xd.step=0.001", "xd"), ("z.step=0.0002 duration=3000", "point-seconds"),
]
for words, needle in BASIN:
    add(Case(f"basin-{words}", ["basin", *words.split(" "), "--no-progress"], needle,
             {"in.csv": GOOD}))

# --- tslip control and the embedded controllers ----------------------------------------------
for words, needle in [
    ("+foo=1", "foo"), ("tolerance=abc", "tolerance"), ("convergence.z=[2,1]", "convergence.z"),
    ("convergence.starts=0", "convergence.starts"), ("controller.horizon=0", "controller.horizon"),
    ("controller.bounds.kv=[2,1]", "controller.bounds.kv"), ("n_jobs=true", "n_jobs"),
    ("out=in.csv", "out"), ("basin.z.step=0", "basin.z"),
]:
    add(Case(f"control-{words}", ["control", *words.split(" "), "--no-progress"], needle,
             {"in.csv": GOOD}))
for words, needle in [("controller=nosuch", "controller"),
                      ("controller.solver.kind=fast", "controller.solver.kind"),
                      ("target.xd=-1", "target.xd"), ("target.hold=0", "target.hold")]:
    add(Case(f"simulate-embedded-{words}", ["simulate", "model=embedded", "controller=mpc",
                                            words], needle))

# --- tslip report ----------------------------------------------------------------------------
RUN_FILES = {
    "bad-json": {"r/manifest.json": "{not json"},
    "list": {"r/manifest.json": "[1, 2]"},
    "no-chunks": {"r/manifest.json": json.dumps({"kind": "sweep"})},
    "chunks-not-list": {"r/manifest.json": manifest(chunks=5)},
    "chunk-entry": {"r/manifest.json": manifest(chunks=[7])},
    "incomplete": {"r/manifest.json": manifest(complete=False, chunks=[
        {"file": "data/chunk-000000.parquet"}])},
    "other-kind": {"r/manifest.json": manifest(kind="basin")},
    "empty": {"r/manifest.json": manifest()},
    "missing-chunk": {"r/manifest.json": manifest(chunks=[
        {"file": "data/chunk-000000.parquet", "rows": 1, "bytes": 4, "sha256": "0" * 64}])},
    "binary": {"r/manifest.json": b"\xff\xfe\x00\x00"},
    "complete-text": {"r/manifest.json": manifest(complete="no")},
    "bytes-text": {"r/manifest.json": manifest(chunks=[
        {"file": "data/chunk-000000.parquet", "rows": 1, "bytes": "4", "sha256": "0" * 64}])},
    "no-manifest": {"r/data/chunk-000000.parquet": "x"},
}
for label, files in RUN_FILES.items():
    needle = "incomplete" if label == "incomplete" else "r"
    add(Case(f"report-manifest-{label}", ["report", "run=r"], needle, files))
for words, needle in [
    ("run=nosuch", "nosuch"), ("run=in.csv", "in.csv"), ("run=", "run"), ("run=null", "run"),
    ("+foo=1", "foo"), ("run=r", "incomplete"), ("partial=abc", "partial"),
    ("+runs.foo=1", "runs.foo"),
    ("runs=abc", "runs"), ("out=in.csv", "out"), ("out=in.csv/x", "out"),
    ("fig6_6_run=3", "fig6_6_run"), ("figures=abc", "figures"), ("figures=[9.9]", "figures"),
    ("figures=[6.3,6.3]", "figures"), ("figures=[6]", "figures"),
    ("reading=nosuch", "reading"),
]:
    add(Case(f"report-{words}", ["report", "run=r", *words.split(" ")], needle,
             {"in.csv": GOOD, **RUN_FILES["incomplete"]}))

# an out= that holds another command's run: the report would replace (or remove) its files
OTHER_RUNS = {"basin": {"b/manifest.json": manifest(kind="basin"), "b/fig3_9.png": "png"},
              "simulate": {"b/simulate.json": "{}", "b/fig3_8.png": "png"},
              "chunks": {"b": None}}
for label, files in OTHER_RUNS.items():
    out = "r/data" if label == "chunks" else "b"
    add(Case(f"report-out-{label}-run", ["report", "run=r", "partial=true", f"out={out}"],
             out, {**RUN_FILES["incomplete"], **files}))
add(Case("report-out-the-run", ["report", "run=r", "partial=true", "out=r"], "sweep run",
         RUN_FILES["incomplete"]))
add(Case("simulate-out-a-sweep-run", ["simulate", "strides=2", "out=r"], "sweep run",
         RUN_FILES["incomplete"]))
add(Case("reproduce-out-a-sweep-run", ["reproduce", "out=r"], "sweep run",
         RUN_FILES["incomplete"]))
add(Case("reproduce-stage-out", ["reproduce", "preset.stages.basin.overrides=[out=x]"],
         "out="))

# --- paths the file system cannot hold, steps too small for a float ---------------------------
LONG = "a" * 300
for words, needle in [(f"out={LONG}", "out"), (f"out=d/{LONG}", "out"),
                      ("grid.z.step=1e-308", "grid.z"), ("grid.xd.step=5e-324", "grid.xd")]:
    add(Case(f"sweep-{words[:40]}", ["sweep", *words.split(" ")], needle, {"d": None}))
for words in ("+hydra.foo=1", "hydra.job.chdir=true", "hydra/launcher=basic"):
    add(Case(f"sweep-{words}", ["sweep", "grid=smoke", words, "out=o"], "hydra"))
add(batch("out-too-long", "--out", GOOD, out=f"{LONG}.csv"))
add(batch("out-is-points", "--points", GOOD, out="in.csv"))
add(Case("points-missing-many-jobs", ["stride", "--points", "nope.csv", "--out", "o.csv",
                                      "n_jobs=512"], "nope.csv"))

# --- tslip reproduce -------------------------------------------------------------------------
EXPECTED_OK = json.dumps({"numbers": {"valid": {"value": 1, "abs": 0}}})
for label, content, needle in [
    ("not-json", "this is not json", "e.json"),
    ("a-list", "[1, 2]", "e.json"),
    ("no-numbers", json.dumps({"numbers": 3}), "e.json"),
    ("text-value", json.dumps({"numbers": {"valid": {"value": "x"}}}), "e.json"),
    ("binary", b"\x80\x81\x82", "e.json"),
    ("nan-tolerance", '{"numbers": {"valid": {"value": 1, "abs": NaN}}}', "e.json"),
    ("huge-integer", '{"numbers": {"valid": {"value": 1%s, "abs": 1}}}' % ("0" * 400), "valid"),
    ("huge-tolerance", '{"numbers": {"valid": {"value": 1, "abs": 1%s}}}' % ("0" * 400),
     "valid"),
    ("deep-nesting", "[" * 100_000 + "]" * 100_000, "e.json"),
    ("unknown-number", json.dumps({"numbers": {"no_such_number": {"value": 1, "abs": 1}}}),
     "no_such_number"),
    ("misspelled-field", json.dumps({"numbers": {"valid": {"value": 202, "tol": 3}}}),
     "valid"),
    ("missing-tolerance", json.dumps({"numbers": {"valid": {"value": 202}}}), "valid"),
    ("boolean-value", json.dumps({"numbers": {"valid": {"value": True, "abs": 0}}}), "valid"),
    ("negative-tolerance", json.dumps({"numbers": {"valid": {"value": 1, "abs": -1}}}),
     "valid"),
]:
    add(Case(f"reproduce-expect-{label}", ["reproduce", "--expect", "e.json", "out=o"], needle,
             {"e.json": content}))
add(Case("reproduce-expect-missing", ["reproduce", "--expect", "nope.json", "out=o"],
         "nope.json"))
add(Case("reproduce-expect-folder", ["reproduce", "--expect", "d", "out=o"], "d", {"d": None}))
add(Case("reproduce-write-expected-under-file",
         ["reproduce", "--write-expected", "in.csv/e.json", "out=o"], "in.csv",
         {"in.csv": GOOD}))
add(Case("reproduce-write-expected-folder", ["reproduce", "--write-expected", "d", "out=o"],
         "d", {"d": None}))
add(Case("reproduce-write-expected-malformed", ["reproduce", "--write-expected", "e.json",
                                                "out=o"], "e.json", {"e.json": "{bad"}))
for words, needle in [
    ("preset=nosuch", "preset"), ("preset.n_jobs=0", "preset.n_jobs"),
    ("preset.n_jobs=abc", "preset.n_jobs"), ("preset.stages.sweep.command=foo", "command"),
    ("preset.stages.sweep.overrides=[n_jobs=abc]", "n_jobs"),
    ("preset.stages.basin.overrides=[duration=inf]", "duration"),
    ("preset.stages.simulate.overrides=[x0.z=abc]", "x0.z"),
    ("preset.stages.sweep.overrides=[grid.z.step=1e-9]", "grid.z"),
    ("~preset.stages.sweep", "sweep"), ("preset.stages.sweep=abc", "preset.stages.sweep"),
    ("preset.name=", "preset.name"), ("+foo=1", "foo"), ("+preset.foo=1", "preset.foo"),
    ("out=in.csv", "out"), ("out=in.csv/x", "out"),
]:
    add(Case(f"reproduce-{words}", ["reproduce", *words.split(" ")], needle, {"in.csv": GOOD}))

# --- the command line itself -----------------------------------------------------------------
for args, needle in [(["nosuch"], "nosuch"), (["stride", "--z"], "--z"),
                     (["sweep", "--no-progress=3"], "--no-progress")]:
    add(Case("cli-" + "-".join(args), args, needle))
add(Case("cli-undecodable-byte", ["sweep", "out=\udcff/x"], "out="))  # a byte argv cannot decode


def _tree(root: Path) -> dict:
    """Every path below ``root`` with its size and content hash (folders: None)."""
    tree = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            tree[rel] = None
        else:
            try:
                tree[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
            except PermissionError:
                tree[rel] = "unreadable"
    return tree


def _prepare(case: Case, where: Path) -> None:
    where.mkdir(parents=True)
    for rel, content in case.files.items():
        path = where / rel
        if content is None:
            path.mkdir(parents=True, exist_ok=True)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    for rel, mode in case.chmod.items():
        os.chmod(where / rel, mode)


class ForkServer:
    """``tests/forkserver.py``: each case a fresh forked process of one warm interpreter."""

    def __init__(self, cwd: Path):
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name(
            "forkserver.py"))], cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            env={**os.environ, "COLUMNS": "100"}, text=True)

    def __call__(self, args: list[str], where: Path, err: Path) -> int | str:
        self.proc.stdin.write(json.dumps({"args": args, "cwd": str(where), "err": str(err),
                                          "timeout": 60}) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())["code"]

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def command_line(args: list[str], where: Path, err: Path) -> int | str:
    """A real ``python -m tslip`` subprocess."""
    env = {**os.environ, "COLUMNS": "100"}
    try:
        res = subprocess.run([sys.executable, "-m", "tslip", *args], cwd=where, env=env,
                             capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "hang"
    err.write_text(res.stderr)
    return res.returncode


def _run(case: Case, where: Path, runner) -> dict:
    _prepare(case, where)
    before = _tree(where)
    err = where.with_name(where.name + ".stderr")  # beside the case's folder, not in it
    code = runner(case.args, where, err)
    stderr = err.read_text() if err.exists() else ""
    after = _tree(where)
    for rel in case.chmod:
        os.chmod(where / rel, 0o755)
    return {"code": code, "stderr": stderr, "before": before, "after": after}


TODO = [c for c in CASES if not (c.root_skips and ROOT) and not _missing(c)]
#: cases also run as a real ``python -m tslip`` subprocess, to show that the fork server runs
#: a command line as the interpreter does: every 20th case and the command line's own errors
SAMPLE = [c for i, c in enumerate(TODO) if i % 20 == 0 or c.name.startswith("cli-")]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every case's outcome through the fork server, and the sample's through real
    subprocesses (key ``("subprocess", name)``), two at a time."""
    base = tmp_path_factory.mktemp("bad-inputs")
    servers = queue.Queue()
    for _ in range(2):
        servers.put(ForkServer(base))

    def forked(ic):
        server = servers.get()
        try:
            return _run(ic[1], base / f"case-{ic[0]:03d}", server)
        finally:
            servers.put(server)

    def real(ic):
        return _run(ic[1], base / f"subprocess-{ic[0]:03d}", command_line)

    try:
        with ThreadPoolExecutor(max_workers=2) as pool:
            outcomes = dict(zip([c.name for c in TODO], pool.map(forked, enumerate(TODO))))
            sampled = pool.map(real, enumerate(SAMPLE))
            outcomes.update({("subprocess", c.name): r for c, r in zip(SAMPLE, sampled)})
    finally:
        while not servers.empty():
            servers.get().close()
    return outcomes


def test_the_cases_have_distinct_names():
    names = [c.name for c in CASES]
    assert len(set(names)) == len(names) >= 250


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(case, results):
    if case.root_skips and ROOT:
        pytest.skip("running as root: permission bits do not stop the writes")
    if _missing(case):
        pytest.skip(f"needs {case.needs} (an optional extra)")
    r = results[case.name]
    lines = r["stderr"].strip().splitlines()
    assert "Traceback" not in r["stderr"]
    assert r["code"] == 2, r["stderr"][-2000:]
    assert len(lines) == 1, r["stderr"]
    assert lines[0].startswith("error: ")
    assert case.needle.lower() in lines[0].lower(), lines[0]
    assert r["after"] == r["before"], "files were written"


@pytest.mark.parametrize("case", SAMPLE, ids=[c.name for c in SAMPLE])
def test_the_fork_server_runs_a_case_as_the_command_line_does(case, results):
    forked, real = results[case.name], results[("subprocess", case.name)]
    assert forked["code"] == real["code"]
    assert forked["stderr"] == real["stderr"]
    assert forked["after"] == forked["before"] and real["after"] == real["before"]
