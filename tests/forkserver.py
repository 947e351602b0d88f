"""Run command lines as ``python -m tslip`` would, without paying the interpreter's start-up.

``python tests/forkserver.py`` imports the command line once, runs one refused command in
process so that every module the refusal path needs is loaded, then reads one JSON request a
line on stdin: ``{"args": [...], "cwd": "...", "err": "...", "timeout": s}``. For each it
forks a child that changes to ``cwd``, sends its stderr to the file ``err``, its stdout to
nowhere and reads its stdin from nowhere, and calls ``tslip.cli.run()`` (the console entry)
with ``args``. The reply, one JSON line on stdout, is ``{"code": exit code}`` or
``{"code": "hang"}`` after ``timeout`` seconds.

Each child is a fresh process with the server's modules already imported, so a case costs its
own work (about a quarter of a second for a refusal) and not the 0.7 s of importing typer,
Hydra and omegaconf. ``tests/test_bad_inputs.py`` checks, on a sample of its cases, that the
outcome is the same as a real ``python -m tslip`` subprocess.
"""

from __future__ import annotations

import json
import os
import sys
import time


def _child(args: list[str], cwd: str, err: str) -> int:
    """In the forked child: run the console entry; never returns.

    The interpreter's own ``sys.stdout`` and ``sys.stderr`` objects (their encoding, error
    handler and buffering) write to the redirected descriptors; stdin is /dev/null; the
    child leads a process group of its own, so that a timeout kills what it started.
    """
    code = 1
    try:
        os.setpgid(0, 0)
        os.chdir(cwd)
        for target, path, flags in ((0, os.devnull, os.O_RDONLY), (1, os.devnull, os.O_WRONLY),
                                    (2, err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
            fd = os.open(path, flags, 0o644)
            os.dup2(fd, target)
            os.close(fd)
        sys.argv = ["tslip", *args]
        from tslip.cli import run
        try:
            run()
            code = 0
        except SystemExit as exc:  # what the interpreter would make of it
            if exc.code is None or isinstance(exc.code, int):
                code = exc.code or 0
            else:
                print(exc.code, file=sys.stderr)
    except BaseException:  # noqa: BLE001 - an uncaught error prints as the interpreter would
        import traceback
        traceback.print_exc()
    finally:
        try:
            import atexit
            atexit._run_exitfuncs()  # what the interpreter runs at its exit
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def run_case(args: list[str], cwd: str, err: str, timeout: float) -> int | str:
    """Fork one child for ``args`` and wait for it (``"hang"`` after ``timeout`` s)."""
    sys.stdout.flush()  # nothing of the server's own output may be copied into the child
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        _child(args, cwd, err)
    deadline = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > deadline:
            try:
                os.killpg(pid, 9)
            except ProcessLookupError:
                pass
            os.waitpid(pid, 0)
            return "hang"
        time.sleep(0.002)


def _warm() -> None:
    """Load what a refusal loads: one refused command, in process, its output sent to
    /dev/null at the descriptors (so no module keeps a stand-in stream); it must be refused."""
    from tslip.cli import run

    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)
    sys.argv = ["tslip", "sweep", "grid.z.step=0"]
    code = 0
    try:
        run()
    except SystemExit as exc:
        code = exc.code
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        for target, fd in zip((1, 2), saved):
            os.dup2(fd, target)
            os.close(fd)
    if code != 2:
        raise SystemExit(f"forkserver: the warm-up command was not refused (exit {code})")


def main() -> None:
    os.environ["COLUMNS"] = "100"
    _warm()
    for line in sys.stdin:
        req = json.loads(line)
        code = run_case(req["args"], req["cwd"], req["err"], float(req.get("timeout", 60)))
        sys.stdout.write(json.dumps({"code": code}) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
