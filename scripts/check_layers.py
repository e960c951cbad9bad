#!/usr/bin/env python3
"""Checks every #include of the library's headers against its layers and its CMake targets.

It reads every file under the include directory (include/cider by default; any extension: .hpp,
.ipp, .h, .inc, ...) and resolves every #include in it the way the compiler does:
  - "x.hpp", "../algo/x.hpp": against the including file's directory first, then against the
    include path (the directory that holds cider/);
  - <cider/x.hpp>, "cider/x.hpp": against the include path;
  - <Eigen/...>, <nlohmann/...>, <zmq.hpp>: the third-party library that provides them (THIRD_PARTY);
  - any other <...>: a standard or system header, not checked.
Then it applies these rules, and prints one line per violation (file:line, the include as written,
the rule broken):
  unknown layer  every file lies in a directory of LAYERS (or is a root file listed there);
  unresolved     an include of the library names an existing file inside the include directory
                 (a quoted include that resolves to nothing, or outside it, is refused);
  rank           a file includes files of its own layer directory and of lower ranks only, never
                 a peer's (same rank) or a higher one's; the umbrella cider.hpp includes ranks up
                 to that of UMBRELLA_TOP only;
  target         the CMake target of the including file links (directly or transitively) the
                 target of the included file, or the third-party target that provides it.
With --map, a Markdown file (docs/design.md) must hold a section '## Map of the headers' whose list
items ("- `core/env.hpp`: ...") name every file under the include directory exactly once:
  map            a file the map does not list, a listed file that does not exist, a file listed twice.
The target graph is read from the top-level CMakeLists.txt (add_library, target_link_libraries).
The map from directories to targets is written below; it is cross-checked against CMakeLists.txt:
every target it names must be defined there, every cider target defined there must be a layer's
(or listed in NOT_LAYER_TARGETS), and the table in CMakeLists.txt's comment ("#   cider::core
detail/ core/ ...") must list the same directories per target.
Exit status: 0 when clean, 1 on any violation, 2 when the input cannot be read.
Usage: scripts/check_layers.py [include/cider] [--cmake CMakeLists.txt] [--map docs/design.md]
       (--cmake defaults to the CMakeLists.txt two directories above the include directory)
"""
import pathlib
import re
import sys

# Directory (or file at the root) -> (rank, CMake target). Lower ranks may not include higher.
LAYERS = {
    "detail": (0, "cider_core"), "version.hpp": (0, "cider_core"),
    "core": (1, "cider_core"),
    "autodiff": (2, "cider_core"),
    "nn": (3, "cider_core"), "optim": (3, "cider_core"), "routing": (3, "cider_core"),
    "losses": (4, "cider_core"),
    "data": (5, "cider_rl"),
    "env": (6, "cider_rl"), "eval": (6, "cider_rl"),
    "algo": (7, "cider_rl"),
    "continual": (8, "cider_rl"),
    "baselines": (9, "cider_baselines"), "fleet": (9, "cider_fleet"),
    "tools": (10, "cider_tools"), "testing": (10, "cider_tools"),
}
UMBRELLA, UMBRELLA_TARGET, UMBRELLA_TOP = "cider.hpp", "cider", "continual"
# Targets of CMakeLists.txt that hold no headers: flags for the project's own binaries.
NOT_LAYER_TARGETS = {"cider_warnings", "cider_local_flags"}
# Include prefix (or exact name) -> the imported CMake target that provides it.
THIRD_PARTY = {
    "Eigen/": "Eigen3::Eigen", "unsupported/Eigen/": "Eigen3::Eigen",
    "nlohmann/": "nlohmann_json::nlohmann_json",
    "zmq.hpp": "cppzmq", "zmq_addon.hpp": "cppzmq",
}
# Known exceptions, each with the reason: {(file relative to the include directory, include as
# written): reason}. Every run prints a warning for each, and an entry that matches nothing is a
# violation (remove it). Empty: include/cider has no exception.
ALLOWED = {
}

MAP_HEADING = "## Map of the headers"
MAP_ITEM = re.compile(r'^- `([^`]+)`', re.M)

INCLUDE = re.compile(r'^[ \t]*#[ \t]*include(?:_next)?\b[ \t]*(.*)$', re.M)
WRITTEN = re.compile(r'^([<"])([^">]+)[">]')
# A string or character literal (kept), or a comment (blanked): one pass, so that "/*" in a string
# does not start a comment.
LITERAL_OR_COMMENT = re.compile(r'"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'|/\*.*?\*/|//[^\n]*', re.S)


class InputError(Exception):
    """The check could not read what it needs (exit status 2)."""


def fail_input(message):
    raise InputError(message)


# --- CMake --------------------------------------------------------------------------------------

def cmake_name(target):
    """cider::core -> cider_core, cider::cider -> cider; other names unchanged."""
    if target == "cider::cider":
        return "cider"
    if target.startswith("cider::"):
        return "cider_" + target[len("cider::"):]
    return target


def display(target):
    """cider_core -> cider::core, cider -> cider::cider (the names users link)."""
    if target == "cider":
        return "cider::cider"
    if target.startswith("cider_"):
        return "cider::" + target[len("cider_"):]
    return target


def strip_cmake_comments(text):
    return "\n".join(line.split("#", 1)[0] for line in text.splitlines())


def cmake_commands(code, command):
    """The argument lists of every call of `command` in CMake code without comments."""
    pattern = re.compile(r'\b' + command + r'\s*\(([^)]*)\)', re.I)
    return [args.split() for args in pattern.findall(code)]


def read_cmake(path):
    """(defined library targets, link graph target -> set of targets) of a CMakeLists.txt."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        fail_input(f"cannot read {path}: {e.strerror}")
    code = strip_cmake_comments(text)
    defined = {args[0] for args in cmake_commands(code, "add_library") if len(args) > 1 and args[1] != "ALIAS"}
    links = {}
    for args in cmake_commands(code, "target_link_libraries"):
        deps = [a for a in args[1:] if a not in ("INTERFACE", "PUBLIC", "PRIVATE") and "$<" not in a]
        links.setdefault(args[0], set()).update(cmake_name(d) for d in deps)
    return text, defined, links


def layer_table_in_comment(text):
    """{target: set of directories} from the comment lines '#   cider::core   detail/ core/ ...'."""
    table = {}
    for target, rest in re.findall(r'^#\s+(cider::\w+)\s+(\w+/.*)$', text, re.M):
        table[cmake_name(target)] = set(re.findall(r'(?<![\w/])(\w+)/(?=[\s,]|$)', rest))
    return table


def cross_check_cmake(path, text, defined, links):
    """Errors where the script's layer map and CMakeLists.txt disagree."""
    errors = []
    ours = {target for _, target in LAYERS.values()} | {UMBRELLA_TARGET}
    for target in sorted(ours - defined):
        errors.append(f"{path}: target {target} ({display(target)}), which check_layers.py maps layers to, "
                      f"is not defined there (add_library)")
    for target in sorted(t for t in defined - ours - NOT_LAYER_TARGETS if t.startswith("cider")):
        errors.append(f"{path}: defines target {target}, which no layer of check_layers.py maps to "
                      f"(add it to LAYERS or NOT_LAYER_TARGETS)")
    linked = set().union(*links.values()) if links else set()
    for provider in sorted(set(THIRD_PARTY.values()) - linked):
        errors.append(f"{path}: no target links {provider}, which check_layers.py expects for third-party headers")
    table = layer_table_in_comment(text)
    if not table:
        errors.append(f"{path}: the comment table of layers per target ('#   cider::core   detail/ core/ ...') is missing")
    for target, dirs in sorted(table.items()):
        mapped = {d for d, (_, t) in LAYERS.items() if t == target and "." not in d}
        if dirs != mapped:
            errors.append(f"{path}: its comment puts {' '.join(sorted(dirs))} in {display(target)}, "
                          f"check_layers.py puts {' '.join(sorted(mapped)) or 'nothing'} there")
    return errors


def reachable(links, start):
    """Every target `start` links, directly or transitively, and itself."""
    seen, todo = {start}, [start]
    while todo:
        for dep in links.get(todo.pop(), ()):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return seen


# --- includes -----------------------------------------------------------------------------------

def blank_comments(text):
    """The text with comments replaced by blanks, keeping line numbers."""
    def blank(m):
        token = m.group(0)
        return token if token[0] in "\"'" else re.sub(r'[^\n]', ' ', token)
    return LITERAL_OR_COMMENT.sub(blank, text)


def includes(path):
    """(line number, include as written) for every #include of a file."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        fail_input(f"cannot read {path}: {e.strerror}")
    code = blank_comments(text)
    return [(code.count("\n", 0, m.start()) + 1, m.group(1).strip()) for m in INCLUDE.finditer(code)]


def third_party(name):
    for prefix, target in THIRD_PARTY.items():
        if name == prefix or (prefix.endswith("/") and name.startswith(prefix)):
            return target
    return None


def resolve(path, written, root):
    """What an include names: ('file', relative path under root) | ('outside', path) |
    ('third_party', target) | ('system', None) | ('missing', None) | ('computed', None)."""
    m = WRITTEN.match(written)
    if not m:
        return "computed", None
    quote, name = m.groups()
    candidates = [path.parent / name] if quote == '"' else []
    candidates.append(root.parent / name)
    for candidate in candidates:
        if candidate.is_file():
            resolved = candidate.resolve()
            try:
                return "file", resolved.relative_to(root.resolve()).as_posix()
            except ValueError:
                return "outside", resolved
    provider = third_party(name)
    if name.startswith("cider/") or (quote == '"' and not provider):
        return "missing", None
    return ("third_party", provider) if provider else ("system", None)


def layer_of(rel):
    """The layer key of a path relative to root: its first directory, or the file at the root."""
    return rel.split("/", 1)[0]


def where(rel):
    """How messages name a file's layer: 'core/' for a directory, the name for a root file."""
    key = layer_of(rel)
    return key if "." in key else key + "/"


def target_of(rel):
    return UMBRELLA_TARGET if rel == UMBRELLA else LAYERS[layer_of(rel)][1]


def rank_error(rel, theirs):
    """Why the file `rel` may not include the file `theirs` by rank, or None."""
    mine, other = layer_of(rel), layer_of(theirs)
    if theirs == UMBRELLA:
        return f"rank rule: {where(rel)} includes the umbrella {UMBRELLA}, which is above every layer"
    if other not in LAYERS:
        return f"unknown layer: {theirs} is in no layer"
    if rel == UMBRELLA:
        top = LAYERS[UMBRELLA_TOP][0]
        if LAYERS[other][0] > top:
            return f"rank rule: the umbrella {UMBRELLA} includes ranks 0-{top} only, {other}/ is rank {LAYERS[other][0]}"
        return None
    if other == mine:
        return None
    mine_rank, other_rank = LAYERS[mine][0], LAYERS[other][0]
    if other_rank > mine_rank:
        return f"rank rule: {mine}/ (rank {mine_rank}) includes {other}/ (rank {other_rank}), a higher layer"
    if other_rank == mine_rank:
        return f"rank rule: {mine}/ includes {other}/, a peer layer (both rank {mine_rank})"
    return None


def target_error(rel, provider, what, links):
    """Why `rel`'s CMake target may not include what `provider` provides, or None."""
    mine = target_of(rel)
    if provider in reachable(links, mine):
        return None
    return (f"target rule: {where(rel)} is in {display(mine)}, which does not link {display(provider)},"
            f" the target of {what}")


def check_include(rel, written, root, path, links):
    """The rules one include breaks, as messages."""
    kind, value = resolve(path, written, root)
    if kind == "computed":
        return ["unresolved: a computed include cannot be checked"]
    if kind == "missing":
        return [f"unresolved: no such file in {root} (system headers are written with <...>)"]
    if kind == "outside":
        return [f"unresolved: resolves to {value}, outside {root} (not installed with the library)"]
    if kind == "system":
        return []
    if kind == "third_party":
        error = target_error(rel, value, written, links)
        return [error] if error else []
    errors = [rank_error(rel, value)]
    if layer_of(value) in LAYERS or value == UMBRELLA:
        errors.append(target_error(rel, target_of(value), where(value), links))
    return [e for e in errors if e]


def check_tree(root, links):
    """(number of files, of includes, violations, allowed exceptions used) of the tree under root."""
    files = sorted(p for p in root.rglob("*") if p.is_file())
    if not files:
        fail_input(f"no files under {root}")
    violations, used, seen = [], [], 0
    for path in files:
        rel = path.relative_to(root).as_posix()
        if rel != UMBRELLA and layer_of(rel) not in LAYERS:
            violations.append(f"{path}: unknown layer: '{layer_of(rel)}' is not a layer of check_layers.py")
            continue
        found = includes(path)
        seen += len(found)
        for line, written in found:
            for error in check_include(rel, written, root, path, links):
                message = f"{path}:{line}: #include {written}: {error}"
                if (rel, written) in ALLOWED:
                    used.append(((rel, written), f"{message} [allowed: {ALLOWED[(rel, written)]}]"))
                else:
                    violations.append(message)
    stale = set(ALLOWED) - {key for key, _ in used}
    violations += [f"ALLOWED lists {rel} including {written}, which is not there any more (remove it)"
                   for rel, written in sorted(stale)]
    return len(files), seen, violations, [message for _, message in used]


# --- the map of the headers ----------------------------------------------------------------------

def map_entries(path):
    """The files named by the list items of the section MAP_HEADING of a Markdown file, in order."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        fail_input(f"cannot read {path}: {e.strerror}")
    start = re.search(r'^' + re.escape(MAP_HEADING) + r'[ \t]*$', text, re.M)
    if not start:
        fail_input(f"{path}: no section '{MAP_HEADING}'")
    end = re.search(r'^## ', text[start.end():], re.M)
    section = text[start.end():start.end() + end.start()] if end else text[start.end():]
    return MAP_ITEM.findall(section)


def check_map(path, root):
    """Violations where the map in `path` and the files under root differ."""
    files = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}
    listed = map_entries(path)
    errors = [f"map: {path} lists {rel} more than once" for rel in sorted({r for r in listed if listed.count(r) > 1})]
    errors += [f"map: {root}/{rel} exists, but the map in {path} ('{MAP_HEADING}') does not list it"
               for rel in sorted(files - set(listed))]
    errors += [f"map: {path} lists {rel}, which does not exist under {root}" for rel in sorted(set(listed) - files)]
    return errors


def parse_args(argv):
    args, cmake, header_map = [], None, None
    it = iter(argv)
    for a in it:
        if a in ("--cmake", "--map"):
            value = next(it, None)
            if value is None:
                fail_input(f"{a} needs a path")
            if a == "--cmake":
                cmake = value
            else:
                header_map = pathlib.Path(value)
        else:
            args.append(a)
    if len(args) > 1:
        fail_input("usage: check_layers.py [include/cider] [--cmake CMakeLists.txt] [--map docs/design.md]")
    root = pathlib.Path(args[0] if args else "include/cider")
    if not root.is_dir():
        fail_input(f"{root} is not a directory")
    if root.resolve().name != "cider":
        fail_input(f"{root}: expected the directory cider/ of an include path (its includes say cider/...)")
    cmake = pathlib.Path(cmake) if cmake else root.resolve().parent.parent / "CMakeLists.txt"
    return root, cmake, header_map


def main(argv):
    try:
        root, cmake, header_map = parse_args(argv)
        text, defined, links = read_cmake(cmake)
        violations = cross_check_cmake(cmake, text, defined, links)
        count, seen, found, used = check_tree(root, links)
        if header_map:
            found += check_map(header_map, root)
    except InputError as e:
        print(f"check_layers: cannot run: {e}", file=sys.stderr)
        return 2
    violations += found
    for message in used:
        print("layer warning (allowed exception):", message)
    for message in violations:
        print("layer violation:", message)
    print(f"check_layers: {count} files, {seen} includes, {len(violations)} violations, "
          f"{len(used)} allowed exceptions")
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
