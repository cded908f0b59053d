"""Run demos with many command lines in ONE process (the imports are paid once): for each
case, ``sys.argv`` is patched, the demo runs through ``runpy`` and its exit is recorded
as a process would see it: ``SystemExit`` gives its code; an uncaught exception goes
through ``sys.excepthook`` (what the interpreter does) and gives code 1.

    python3 cli_harness.py < cases.json > results.json

cases: ``[{"demo": path, "argv": [...]}, ...]``; results: ``[{"code", "stderr",
"stdout", "seconds"}, ...]`` in the same order. Used by ``test_cli.py``.
"""

from __future__ import annotations

import contextlib
import io
import json
import runpy
import sys
import time


def run_one(demo: str, argv: list[str]) -> dict:
    sys.argv = [demo, *argv]
    sys.excepthook = sys.__excepthook__
    err, out = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            runpy.run_path(demo, run_name="__main__")
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
            if not isinstance(e.code, (int, type(None))):
                print(e.code, file=sys.stderr)
        except Exception as e:             # noqa: BLE001 - what the interpreter would do
            sys.excepthook(type(e), e, e.__traceback__)
            code = 1
    return {"code": code, "stderr": err.getvalue(), "stdout": out.getvalue(),
            "seconds": time.perf_counter() - start}


def main() -> None:
    cases = json.load(sys.stdin)
    results = [run_one(c["demo"], c["argv"]) for c in cases]
    sys.stdout.write(json.dumps(results))


if __name__ == "__main__":
    main()
