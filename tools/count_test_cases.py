#!/usr/bin/env python3
"""Counts the GoogleTest cases of a ctest run from their XML reports (GTEST_OUTPUT=xml:DIR/):
how many ran and how many were skipped, with the skipped ones' reasons grouped, so that a clone
without the LM-O sample sees what it did not test.
Usage: tools/count_test_cases.py DIR"""
import collections
import pathlib
import sys
import xml.etree.ElementTree as ET


def main(folder: str) -> int:
    ran = skipped = failed = 0
    reasons = collections.Counter()
    files = sorted(pathlib.Path(folder).glob("*.xml"))
    if not files:
        print(f"count_test_cases: no GoogleTest reports in {folder}", file=sys.stderr)
        return 1
    for path in files:
        for case in ET.parse(path).getroot().iter("testcase"):
            if case.get("status") == "notrun":
                continue  # filtered out of this run (--gtest_filter), counted where it ran
            skip = case.find("skipped")
            if skip is not None:
                skipped += 1
                # The element's text is "FILE:LINE\nREASON"; the reason groups the skips.
                lines = [l for l in (skip.text or skip.get("message") or "").split("\n") if l.strip()]
                reasons[(lines[-1] if lines else "no reason given")[:150]] += 1
            else:
                ran += 1
                failed += case.find("failure") is not None
    total = ran + skipped
    print(f"C++ test cases: {ran} of {total} ran ({100 * ran / max(total, 1):.1f}%), {skipped} skipped, {failed} failed")
    for reason, n in reasons.most_common():
        print(f"  {n} skipped: {reason}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "build/test-results"))
