#!/usr/bin/env python3
"""The repository's .clang-format applied to every C++ file git tracks under src/ and test/:
writes one JUnit test case into OUT_DIR/format.xml (make test counts it), failing and naming each
file that is not formatted with the diff's first lines; exits 1 if any is not.
    scripts/check_format.py OUT_DIR        (scripts/check_format.py --fix formats them instead)"""
import pathlib
import subprocess
import sys
from xml.sax.saxutils import escape

ROOT = pathlib.Path(__file__).resolve().parent.parent
CLANG_FORMAT = "/usr/bin/clang-format"


def cpp_files():
    out = subprocess.run(["git", "ls-files", "src", "test"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [f for f in out.split() if f.endswith((".cpp", ".h"))]


def main(argv):
    if len(argv) != 2:
        print(__doc__)
        return 2
    files = cpp_files()
    if argv[1] == "--fix":
        subprocess.run([CLANG_FORMAT, "-i", *files], cwd=ROOT, check=True)
        return 0
    bad = []
    for f in files:
        src = (ROOT / f).read_text()
        fmt = subprocess.run([CLANG_FORMAT, f"--assume-filename={f}"], cwd=ROOT, input=src, capture_output=True,
                             text=True, check=True).stdout
        if fmt == src:
            continue
        diff = subprocess.run(["diff", "-u", f, "-"], cwd=ROOT, input=fmt, capture_output=True, text=True).stdout
        bad.append(f"{f}\n" + "\n".join(diff.splitlines()[2:10]))
        print(f"not formatted: {f} (fix: scripts/check_format.py --fix)")
    case = '  <testcase classname="format" name="clang_format_of_every_cpp_file"'
    if bad:
        msg = f"{len(bad)} of {len(files)} files are not clang-formatted (scripts/check_format.py --fix)"
        case += f'><failure message="{escape(msg)}">{escape(chr(10).join(bad))}</failure></testcase>'
    else:
        case += "/>"
    out = pathlib.Path(argv[1])
    out.mkdir(parents=True, exist_ok=True)
    (out / "format.xml").write_text(f'<?xml version="1.0"?>\n<testsuite name="format" tests="1" failures="{int(bool(bad))}">\n'
                                    f"{case}\n</testsuite>\n")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
