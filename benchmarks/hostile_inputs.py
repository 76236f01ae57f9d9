"""Run every hostile input of ``benchmarks/hostile_cases/`` and count what became of them.

Run: ``python benchmarks/hostile_inputs.py [--only readers,server] [--timeout 20] [--memory-gb 4] [-v]``

Each case runs in a child process (forked, one per family, restarted after
a crash) under a wall-clock limit per case and a memory limit for the
process. Outcomes: ``named error`` and ``ok`` / ``exit`` as the case expects
are good; ``traceback`` (an exception not of the aam family, or an escaped
one from the CLI), ``hang``, ``memory``, ``crash`` and ``wrong`` (no error
where one was expected, or the reverse) are not. Exit status: the number of
bad outcomes (0 when every case behaved).
"""

import argparse
import contextlib
import importlib
import io
import multiprocessing
import os
import pkgutil
import resource
import signal
import sys
import tempfile
import traceback
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import aam  # noqa: E402
import hostile_cases  # noqa: E402

GOOD = ("named error", "ok", "exit")


class _Timeout(BaseException):
    """Raised by the alarm inside a case that runs too long (not an Exception: nothing swallows it)."""


def _on_alarm(signum, frame):
    raise _Timeout()


def _outcome(case, timeout):
    """Run one case here; its outcome and a detail line."""
    signal.signal(signal.SIGALRM, _on_alarm)
    signal.alarm(timeout)
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            value = case.run()
    except _Timeout:
        return "hang", f"no answer within {timeout} s"
    except MemoryError:
        return "memory", "MemoryError"
    except aam.AAMError as exc:
        return ("named error" if case.expect == "error" else "wrong"), f"{type(exc).__name__}: {exc}"[:300]
    except BaseException as exc:  # noqa: BLE001 -- whatever escapes is what is counted
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return "traceback", tb[:300]
    finally:
        signal.alarm(0)
    if case.expect == "exit":
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        if value in (1, 2) and "Traceback" not in err.getvalue() and lines:
            return "exit", f"status {value}: {lines[-1][:200]}"
        return "wrong", f"status {value!r}, stderr {err.getvalue()[-200:]!r}"
    if case.expect == "error":
        return "wrong", f"no error (returned {type(value).__name__})"
    return "ok", ""


def _child(family, start, timeout, memory_gb, queue):
    """Run the cases of `family` from index `start` on, reporting each (index, outcome, detail) on the
    pipe `queue` (a pipe, not a multiprocessing queue: its sends are written at once, so a case that
    kills the process cannot take the report of the one before with it)."""
    limit = int(memory_gb * 2 ** 30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    folder = Path(tempfile.mkdtemp(prefix=f"aam_hostile_{family}_"))
    module = importlib.import_module(f"hostile_cases.{family}")
    cases = module.cases(folder)
    queue.send(("count", len(cases), None))
    for i in range(start, len(cases)):
        queue.send(("start", i, cases[i].name))
        outcome, detail = _outcome(cases[i], timeout)
        queue.send(("done", i, (cases[i].name, outcome, detail)))
    queue.send(("end", None, None))


def run_family(family, timeout, memory_gb):
    """Every case of one family, restarting the child after a crash; a list of (name, outcome, detail)."""
    ctx = multiprocessing.get_context("fork")
    results, start, total = [], 0, None
    while total is None or start < total:
        receive, send = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_child, args=(family, start, timeout, memory_gb, send))
        child.start()
        send.close()
        current, waited = None, 0.0
        while True:
            if not receive.poll(0.5):
                waited += 0.5
                if not child.is_alive() and not receive.poll(0):   # it died
                    break
                if waited > timeout + 30:                           # a hang the alarm could not reach
                    child.kill()
                    break
                continue
            try:
                kind, index, payload = receive.recv()
            except EOFError:
                break
            waited = 0.0
            if kind == "count":
                total = index
            elif kind == "start":
                current = (index, payload)
            elif kind == "done":
                results.append(payload)
                start, current = index + 1, None
            elif kind == "end":
                start = total
                break
        child.join(5)
        if child.is_alive():
            child.kill()
            child.join()
        if current is not None:                  # the case that took the child down
            code = child.exitcode
            outcome = {-9: "memory or killed", None: "hang"}.get(code, "crash")
            results.append((current[1], outcome, f"child exit code {code}"))
            start = current[0] + 1
        if total is None:                        # could not even list the cases
            results.append((f"{family}: import", "crash", f"child exit code {child.exitcode}"))
            break
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="comma-separated families (module names in hostile_cases/)")
    parser.add_argument("--timeout", type=int, default=20, help="seconds per case")
    parser.add_argument("--memory-gb", type=float, default=4.0, help="address-space limit of a child")
    parser.add_argument("-v", "--verbose", action="store_true", help="print every case, not only the bad ones")
    args = parser.parse_args()
    families = sorted(m.name for m in pkgutil.iter_modules(hostile_cases.__path__))
    if args.only:
        families = [f for f in families if f in args.only.split(",")]
    totals, bad = Counter(), 0
    for family in families:
        results = run_family(family, args.timeout, args.memory_gb)
        counts = Counter(outcome for _, outcome, _ in results)
        totals.update(counts)
        print(f"\n{family}: {len(results)} cases: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        for name, outcome, detail in results:
            if outcome not in GOOD or args.verbose:
                print(f"  [{outcome}] {name}: {detail}")
                bad += outcome not in GOOD
    print(f"\nall: {sum(totals.values())} cases: " + ", ".join(f"{k} {v}" for k, v in sorted(totals.items()))
          + f"; bad {bad}")
    return min(bad, 125)


if __name__ == "__main__":
    sys.exit(main())
