#!/usr/bin/env python3
"""Checks that the repository's text refers only to files in the repository.

  check_references.py [repo root]     exit 0 when every reference resolves

Scans README.md, docs/, models/README.md, examples/ and every source, proto, config, CMake and
script file for paths into the tree (core/..., docs/x.md, configs/y.pbtxt, ...) and reports each
that names no file or folder, and any mention of a design document that is not in the
repository. Paths with wildcards or placeholders (*, <name>, {a,b}, N, P/...) are patterns, not
files, and are skipped; so are generated files (*.pb.h, *.pb.cc, tbp_build_config.h) and
paths under build/ or out/.
"""
import os
import re
import subprocess
import sys

TOP = ("core", "geometry", "model", "data", "eval", "stages", "plugins", "train", "apps", "bench",
       "configs", "models", "scripts", "tests", "docs", "examples", "proto", "cmake")
PATH = re.compile(r"(?<![\w./-])((?:%s)/[\w./-]*[\w/])" % "|".join(TOP))
FOREIGN = re.compile(r"\b(DESIGN\.md|architecture\.md|eval-protocol\.md|nuscenes-format\.md|style\.md|"
                     r"layout-proposal\.md)\b")
TEXT = re.compile(r"\.(h|cc|proto|txt|sh|py|pbtxt|cmake|in|md)$")


def tracked(root):
    out = subprocess.run(["git", "-C", root, "ls-files", "-co", "--exclude-standard"], capture_output=True,
                         text=True, check=True).stdout.split()
    return [f for f in out if TEXT.search(f) and os.path.isfile(os.path.join(root, f))]


def resolves(root, path, source):
    path = path.rstrip(".")
    if re.search(r"[*<>{}]|\.\.\.", path) or path.endswith((".pb.h", ".pb.cc")):
        return True
    # prefixed by the file's own folder in a few CMake and test contexts: try both
    for base in (root, os.path.join(root, os.path.dirname(source))):
        for suffix in ("", ".h", ".cc"):  # "core/plugin_loader" names the .h/.cc pair
            if os.path.exists(os.path.join(base, path + suffix)):
                return True
    return False


def main():
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), ".."))
    problems = []
    files = tracked(root)
    for f in files:
        if f == "scripts/check_references.py" or f.startswith("tests/tools/"):
            continue
        with open(os.path.join(root, f), encoding="utf-8", errors="replace") as fh:
            for number, line in enumerate(fh, 1):
                for m in FOREIGN.finditer(line):
                    problems.append(f"{f}:{number}: mentions {m.group(1)}, which is not in the repository")
                for m in PATH.finditer(line):
                    p = m.group(1)
                    if line[m.end():m.end() + 1] in ("*", "<", "{", "["):
                        continue  # a pattern: temporal_<name>, tbp_former_*.pbtxt, rigid.{h,cc}
                    if p.startswith(("build/", "out/")) or "/build/" in p:
                        continue
                    if not resolves(root, p, f):
                        problems.append(f"{f}:{number}: {p} does not exist")
    for p in problems:
        print("references: " + p)
    print(f"references: {len(files)} files, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
