"""Reads valgrind --xml=yes output and reports the errors whose stack has a frame in one of
the given shared objects (by path substring): the FMU binaries. Everything else in a CPython
process (the interpreter, numpy, libffi, lxml, the C++ runtime of libcosimpy) is noise for
this purpose: those libraries are not ours and their valgrind reports are known false
positives or one-off allocations kept until exit.

usage: python vgfilter.py VALGRIND.xml SUBSTRING [SUBSTRING...] [--no-leaks]
(--no-leaks: ignore Leak_* records, for hosts that do not free everything they make)
Exit status 1 if any such error exists (printed), 0 otherwise; a summary line either way."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from collections import Counter


def main() -> int:
    args = sys.argv[1:]
    no_leaks = "--no-leaks" in args
    args = [a for a in args if a != "--no-leaks"]
    path, needles = args[0], args[1:]
    # valgrind may write a truncated document if the process is killed; parse what is there.
    text = open(path, encoding="utf-8", errors="replace").read()
    if "</valgrindoutput>" not in text:
        text += "</valgrindoutput>"
    root = ET.fromstring(text)
    ours, others = [], Counter()
    for err in root.iter("error"):
        kind = err.findtext("kind", "?")
        if no_leaks and kind.startswith("Leak_"):
            others[kind] += 1
            continue
        objs = [f.findtext("obj", "") for f in err.iter("frame")]
        if any(n in o for o in objs for n in needles):
            ours.append(err)
        else:
            others[kind] += 1
    for err in ours:
        kind = err.findtext("kind", "?")
        what = err.findtext("what") or err.findtext("xwhat/text") or ""
        print(f"FMU error: {kind}: {what}")
        for f in err.iter("frame"):
            print(f"    {f.findtext('fn', '?')} ({f.findtext('obj', '')}) {f.findtext('file', '')}:{f.findtext('line', '')}")
    print(
        f"valgrind: {len(ours)} errors with a frame in {needles}; "
        f"{sum(others.values())} ignored (elsewhere: interpreter and third-party libraries; or leaks with --no-leaks): {dict(others)}"
    )
    return 1 if ours else 0


if __name__ == "__main__":
    sys.exit(main())
