#!/usr/bin/env python3
"""Checks that the user guide's C++ blocks are excerpts of the snippets that CTest builds and runs.

Usage: check_excerpts.py <user-guide.md> <snippets directory>

Every ```cpp block of the guide must follow a line `<!-- snippet: NAME.cpp -->` naming a file of
the snippets directory, and its lines must be lines of that file: consecutive, starting anywhere,
except that a line holding only `// ...` (any indentation) stands for lines left out. Every
snippet must be shown at least once. Exit status 1 with one message per problem otherwise.
"""
import pathlib
import re
import sys

GAP = "// ..."


def excerpt_error(block, source):
    """None if `block` (lines) is an excerpt of `source` (lines), else a description."""
    segments, current = [], []  # runs of consecutive lines between '// ...' lines
    for number, line in enumerate(block, 1):
        if line.strip() == GAP:
            segments.append(current)
            current = []
        else:
            current.append((number, line))
    segments.append(current)
    pos = 0  # each run is placed at its earliest fit after the previous one
    for run in (r for r in segments if r):
        lines = [l for _, l in run]
        fit = next((p for p in range(pos, len(source) - len(lines) + 1) if source[p:p + len(lines)] == lines), None)
        if fit is None:
            # The longest prefix of the run found in order, to name the first line that differs.
            best = max(range(len(lines) + 1), key=lambda n: n if any(source[p:p + n] == lines[:n] for p in range(pos, len(source) - n + 1)) else -1)
            number, line = run[best]
            return (f"block line {number} does not follow on in the snippet (after its line {pos}): {line.strip()!r} "
                    f"(mark left-out lines with '{GAP}')")
        pos = fit + len(lines)
    return None


def main():
    guide, snippets = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    lines = guide.read_text(encoding="utf-8").splitlines()
    errors, shown, blocks = [], set(), 0
    for i, line in enumerate(lines):
        if line.strip() != "```cpp":
            continue
        blocks += 1
        marker = re.fullmatch(r"<!-- snippet: (\S+) -->", lines[i - 1].strip()) if i > 0 else None
        if not marker:
            errors.append(f"{guide}:{i + 1}: C++ block without a '<!-- snippet: NAME.cpp -->' line before it")
            continue
        end = next((j for j in range(i + 1, len(lines)) if lines[j].strip() == "```"), None)
        if end is None:
            errors.append(f"{guide}:{i + 1}: C++ block is not closed")
            continue
        source_file = snippets / marker.group(1)
        if not source_file.is_file():
            errors.append(f"{guide}:{i}: {source_file} does not exist")
            continue
        shown.add(source_file.name)
        source = [l.rstrip() for l in source_file.read_text(encoding="utf-8").splitlines()]
        problem = excerpt_error([l.rstrip() for l in lines[i + 1:end]], source)
        if problem:
            errors.append(f"{guide}:{i + 1}: not an excerpt of {source_file}: {problem}")
    for f in sorted(snippets.glob("*.cpp")):
        if f.name not in shown:
            errors.append(f"{f}: not shown in {guide}")
    for e in errors:
        print(e)
    print(f"{blocks} C++ blocks, {len(shown)} snippets shown, {len(errors)} problems")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
