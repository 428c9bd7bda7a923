#!/usr/bin/env python3
"""Aggregates the JUnit XML files catkin's run_tests wrote; prints per-suite failures, then
`N passed, N failed` as the last line. Exit status 1 on any failure or when no test ran."""
import pathlib
import sys
import xml.etree.ElementTree as ET


def main(root: str) -> int:
    files = sorted(pathlib.Path(root).rglob("*.xml"))
    passed = failed = skipped = 0
    for f in files:
        try:
            tree = ET.parse(f)
        except ET.ParseError as e:
            print(f"unreadable test result {f}: {e}")
            failed += 1
            continue
        for case in tree.iter("testcase"):
            name = f"{case.get('classname', '?')}.{case.get('name', '?')}"
            if case.find("failure") is not None or case.find("error") is not None:
                failed += 1
                print(f"FAILED: {name} ({f.name})")
                # the assertion's own words (file:line and message), so a CI log says why
                for node in list(case.iter("failure")) + list(case.iter("error")):
                    text = (node.get("message") or "") + "\n" + (node.text or "")
                    lines = list(dict.fromkeys(ln.rstrip() for ln in text.splitlines() if ln.strip()))  # message and text repeat
                    for ln in lines[:12]:
                        print(f"    {ln[:300]}")
            elif case.find("skipped") is not None or case.get("status") == "notrun":
                skipped += 1
            else:
                passed += 1
    if not files:
        print(f"no test results under {root}")
    line = f"{passed} passed, {failed} failed"
    if skipped:
        line += f", {skipped} skipped"
    print(line)
    return 0 if failed == 0 and passed > 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "build/test_results"))
