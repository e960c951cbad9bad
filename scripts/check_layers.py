#!/usr/bin/env python3
"""Fails when a header of include/cider includes one of a higher layer (or a peer layer).

Layers, lowest first; a header may include headers of its own directory and of lower layers
only. Directories on one rank are peers and may not include each other. cider.hpp, the umbrella,
may include everything up to algo/ but not the layers above it.
Usage: scripts/check_layers.py [include dir, default include/cider]
"""
import pathlib
import re
import sys

RANK = {
    "detail": 0, "version.hpp": 0,
    "core": 1,
    "autodiff": 2,
    "nn": 3, "optim": 3, "routing": 3,
    "losses": 4,
    "data": 5,
    "env": 6, "eval": 6,
    "algo": 7,
    "baselines": 8, "fleet": 8,
    "tools": 9, "testing": 9,
}
UMBRELLA = "cider.hpp"
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]cider/([^">]+)[">]', re.M)


def layer(relative):
    return relative.split("/", 1)[0]


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "include/cider")
    errors = []
    headers = sorted(p for p in root.rglob("*.hpp"))
    if not headers:
        sys.exit(f"check_layers: no headers under {root}")
    for path in headers:
        rel = path.relative_to(root).as_posix()
        mine = layer(rel)
        if rel != UMBRELLA and mine not in RANK:
            errors.append(f"{rel}: directory '{mine}' is not a known layer (add it to RANK in {sys.argv[0]})")
            continue
        for target in INCLUDE.findall(path.read_text(encoding="utf-8")):
            theirs = layer(target)
            if theirs not in RANK:
                errors.append(f"{rel}: includes cider/{target} from unknown layer '{theirs}'")
            elif rel == UMBRELLA:
                if RANK[theirs] > RANK["algo"]:
                    errors.append(f"{rel}: the umbrella header includes cider/{target} (layer '{theirs}' is above algo/)")
            elif theirs == mine:
                continue
            elif RANK[theirs] > RANK[mine]:
                errors.append(f"{rel}: includes cider/{target}, a higher layer ('{theirs}' above '{mine}')")
            elif RANK[theirs] == RANK[mine]:
                errors.append(f"{rel}: includes cider/{target}, a peer layer ('{theirs}' beside '{mine}')")
    for e in errors:
        print("layer violation:", e)
    print(f"check_layers: {len(headers)} headers, {len(errors)} violations")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
