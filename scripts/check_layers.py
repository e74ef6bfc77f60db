#!/usr/bin/env python3
"""Check the source tree's structure: include cycles, layering, third-party homes, file length.

Usage:
    python3 scripts/check_layers.py [REPO_ROOT] [--rule cycles|layers|thirdparty|length]... [--quiet]
                                    [--debts FILE]
    python3 scripts/check_layers.py --self-test

REPO_ROOT defaults to the parent of this script's folder. Every rule runs unless --rule (repeatable)
picks a subset. --quiet prints nothing when all passes and drops the note about unresolved includes;
violations always print. Exit status: 0 clean, 1 violations (or a failed self-test), 2 bad REPO_ROOT.

  cycles      A unit is a path stem (server/bake/spec.cpp + .hpp = server/bake/spec; a lone file is
              its own unit). Quoted includes resolve against the including file's folder, server/,
              client/, then the repo root; unresolved ones stay out of the graph. Every strongly
              connected component of 2+ units is reported with each include (file:line) inside it.
  layers      A unit's layer is its top folder (LAYERS). It may include its own folder or lower
              layers, not equal ones (io, cl) or higher ones; server/ never includes client/. The
              C++ client may include only client/ and SHARED_FOLDERS; those only each other.
  thirdparty  Third-party headers only in the folders THIRD_PARTY_HOMES gives them.
  length      No .cpp/.hpp/.h/.cc/.py file under server/ or client/ over MAX_LINES lines.

C++ is scanned under server/ and client/ (minus NOT_CPP) and any SHARED_FOLDERS outside them.

--debts FILE lists violations known and scheduled to go, one "RULE | KEY" a line ('#' comments):
they are shown, not failed. The list can only shrink: a debt that no longer occurs fails the run
until its line is removed. KEY is the violation without line numbers or counts (debt_key).
"""
import argparse
import os
import re
import shutil
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

LAYERS = {
    "server/common": 0,
    "server/io": 1,
    "server/cl": 1,
    "server/bake": 2,
    "server/store": 3,
    "server/service": 4,
    "server/main": 5,
}
CLIENT = "client"
SHARED_FOLDERS = ("server/spec", "common/spec", "spec")  # a shared spec library, where one exists
THIRD_PARTY_HOMES = {  # include prefix ("X/") or exact name -> the folders that may include it
    "CL/": ("server/cl",),
    "OpenCL/": ("server/cl",),
    "OpenImageIO/": ("server/io",),
    "httplib.h": ("server/service", "client"),
    "sqlite3.h": ("server/store", "server/service"),
    "libpq-fe.h": ("server/store", "server/service"),
}
SCAN_ROOTS = ("server", "client")
NOT_CPP = ("client/python", "client/blender")
INCLUDE_SEARCH = ("server", "client", "")  # tried after the including file's own folder
CPP_SUFFIXES = (".cpp", ".hpp", ".h", ".cc")
MAX_LINES = 600
RULES = ("cycles", "layers", "thirdparty", "length")
SUMMARY_LABELS = {"cycles": "cycles", "layers": "upward includes", "thirdparty": "third-party",
                  "length": "long files"}
PASS_PHRASES = {"cycles": "no cycles", "layers": "layers point down",
                "thirdparty": "third-party headers at home", "length": f"no files over {MAX_LINES} lines"}
INCLUDE_RE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')
LITERAL_RE = re.compile(r'"(?:\\.|[^"\\])*"?|\'(?:\\.|[^\'\\])*\'?')


def is_under(path, folder):
    return folder == "" or path == folder or path.startswith(folder + "/")


def walk_files(root, folders, suffixes, skip=()):
    """Sorted repo-relative posix paths of the files ending in `suffixes` under `folders`."""
    found = set()
    for folder in folders:
        for dirpath, dirnames, filenames in os.walk(root / folder):
            rel = Path(dirpath).relative_to(root).as_posix()
            dirnames[:] = [d for d in dirnames if not d.startswith(".") and d != "__pycache__"
                           and not any(is_under(f"{rel}/{d}", s) for s in skip)]
            found.update(f"{rel}/{name}" for name in filenames if name.endswith(suffixes))
    return sorted(found)


def cpp_files(root):
    shared_outside = [f for f in SHARED_FOLDERS if not any(is_under(f, r) for r in SCAN_ROOTS)]
    return walk_files(root, [*SCAN_ROOTS, *shared_outside], CPP_SUFFIXES, skip=NOT_CPP)


def pending_terminator(line, pending):
    """The block-comment or raw-string terminator still open at the end of `line`, or None."""
    i = 0
    while i < len(line):
        if pending:
            end = line.find(pending, i)
            if end < 0:
                return pending
            i, pending = end + len(pending), None
        elif line.startswith("//", i):
            return None
        elif line.startswith("/*", i):
            pending, i = "*/", i + 2
        elif line[i] == '"' and i and line[i - 1] == "R" and "(" in line[i:]:
            paren = line.index("(", i)
            pending, i = ")" + line[i + 1:paren] + '"', paren + 1
        elif line[i] == '"' or (line[i] == "'" and not (i and line[i - 1].isalnum())):
            i = LITERAL_RE.match(line, i).end()  # a ' after a digit is a digit separator
        else:
            i += 1
    return pending


def read_includes(root, path):
    """(line number, '<' or '"', target) of each #include outside comments and raw strings."""
    found, pending = [], None
    for number, line in enumerate((root / path).read_text(errors="replace").splitlines(), 1):
        match = None if pending else INCLUDE_RE.match(line)
        if match:
            found.append((number, match.group(1), match.group(2).strip()))
        pending = pending_terminator(line, pending)
    return found


def resolve_quoted(root, including, target):
    for base in (os.path.dirname(including), *INCLUDE_SEARCH):
        candidate = os.path.normpath(os.path.join(base, target)).replace(os.sep, "/")
        if not candidate.startswith("..") and (root / candidate).is_file():
            return candidate
    return None


def unit_of(path):
    return os.path.splitext(path)[0]


def layer_folder(path):
    """A shared folder, 'client', 'server/<x>', 'server' (for a file loose in server/), or None."""
    shared = [folder for folder in SHARED_FOLDERS if is_under(path, folder)]
    if shared or is_under(path, CLIENT):
        return (shared + [CLIENT])[0]
    parts = path.split("/")
    return "/".join(parts[:-1][:2]) if parts[0] == "server" else None


def reachable_from(adjacency, start):
    seen, pending = set(), [start]
    while pending:
        for nxt in adjacency.get(pending.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                pending.append(nxt)
    return seen


def cyclic_components(adjacency):
    """The strongly connected components of 2+ units (the graph has no self-loops)."""
    reach = {node: reachable_from(adjacency, node) for node in adjacency}
    components = {frozenset(m for m in reach[node] if node in reach.get(m, ()))
                  for node in adjacency if node in reach[node]}
    return sorted(sorted(component) for component in components)


def check_cycles(edges):
    adjacency = defaultdict(set)
    for src, dst in edges:
        adjacency[src].add(dst)
    found = []
    for component in cyclic_components(adjacency):
        lines = [f"cycle of {len(component)} units: {', '.join(component)}"]
        for (src, dst), sites in sorted(edges.items()):
            if src in component and dst in component:
                lines += [f"    {site}: {src} -> {dst}" for site in sites]
        found.append("\n".join(lines))
    return found


def describe(folder):
    return f"{folder} (layer {LAYERS[folder]})" if folder in LAYERS else folder or "the repo root"


def layer_violation(src_folder, dst_path):
    """Why a file in `src_folder` may not include `dst_path`, or None when it may."""
    dst_folder = layer_folder(dst_path)
    edge = f"of {dst_path}: {describe(src_folder)} -> {describe(dst_folder)}"
    if src_folder == CLIENT or src_folder in SHARED_FOLDERS:
        allowed = (CLIENT,) * (src_folder == CLIENT) + SHARED_FOLDERS
        if dst_folder in allowed:
            return None
        return f"include outside its stack {edge}; {src_folder} may include only {', '.join(allowed)}"
    if dst_folder == CLIENT:
        return f"include {edge}; server/* must never include client/"
    if dst_folder not in LAYERS or dst_folder == src_folder or LAYERS[dst_folder] < LAYERS[src_folder]:
        return None  # allowed, or into the repo root, a shared folder or an unknown layer (reported once)
    return f"{'sideways' if LAYERS[dst_folder] == LAYERS[src_folder] else 'upward'} include {edge}"


def check_layers(files, resolved):
    """Violations (unknown layers first) and how many of them are unknown layers."""
    unknown = {}
    for path in files:
        folder = layer_folder(path)
        if folder and folder not in LAYERS and folder not in SHARED_FOLDERS and folder != CLIENT:
            unknown.setdefault(folder, path)
    found = [f"{'a file loose in server/' if folder == 'server' else folder}: unknown layer: "
             f"add it to LAYERS (e.g. {example})" for folder, example in sorted(unknown.items())]
    for src, line, dst in resolved:
        why = None if layer_folder(src) in unknown else layer_violation(layer_folder(src), dst)
        if why:
            found.append(f"{src}:{line}: {why}")
    return found, len(unknown)


def check_third_party(includes):
    found = []
    for src, line, bracket, target in includes:
        for header, homes in THIRD_PARTY_HOMES.items():
            matches = target.startswith(header) if header.endswith("/") else target == header
            if matches and not any(is_under(src, home) for home in homes):
                shown = f"<{target}>" if bracket == "<" else f'"{target}"'
                found.append(f"{src}:{line}: {shown} belongs only under {', '.join(homes)}")
    return found


def check_length(root):
    found = []
    for path in walk_files(root, SCAN_ROOTS, CPP_SUFFIXES + (".py",)):
        data = (root / path).read_bytes()
        lines = data.count(b"\n") + (1 if data and not data.endswith(b"\n") else 0)
        if lines > MAX_LINES:
            found.append(f"{path}: {lines} lines (limit {MAX_LINES})")
    return found


def run_checks(root, rules):
    """({rule: [violation, ...]} for the chosen rules, tree statistics)."""
    files = cpp_files(root)
    includes, resolved, unresolved, edges = [], [], [], defaultdict(list)
    for src in files:
        for line, bracket, target in read_includes(root, src):
            includes.append((src, line, bracket, target))
            dst = resolve_quoted(root, src, target) if bracket == '"' else None
            if bracket == '"' and dst is None:
                unresolved.append(f'{src}:{line}: "{target}"')
            elif dst:
                resolved.append((src, line, dst))
                if unit_of(src) != unit_of(dst):
                    edges[(unit_of(src), unit_of(dst))].append(f"{src}:{line}")
    results, unknown_layers = {}, 0
    if "cycles" in rules:
        results["cycles"] = check_cycles(edges)
    if "layers" in rules:
        results["layers"], unknown_layers = check_layers(files, resolved)
    if "thirdparty" in rules:
        results["thirdparty"] = check_third_party(includes)
    if "length" in rules:
        results["length"] = check_length(root)
    return results, {"units": len({unit_of(f) for f in files}), "includes": len(resolved),
                     "unresolved": unresolved, "unknown_layers": unknown_layers}


def debt_key(rule, violation):
    """What names a violation across edits: its first line, without line numbers or counts."""
    first = violation.split("\n")[0]
    if rule == "length":
        return first.split(":")[0]
    return re.sub(r"^(\S+?):\d+: ", r"\1: ", first)


def read_debts(path):
    debts = set()
    for raw in Path(path).read_text().splitlines():
        line = raw.split("#")[0].strip()
        if line:
            rule, _, key = (part.strip() for part in line.partition("|"))
            debts.add((rule, key))
    return debts


def settle_debts(results, debts):
    """Removes the known debts from `results`; returns (their violations, debts no longer seen)."""
    known, seen = [], set()
    for rule, found in results.items():
        kept = []
        for violation in found:
            key = (rule, debt_key(rule, violation))
            if key in debts:
                seen.add(key)
                known.append(f"[{rule}] {violation.splitlines()[0]}")
            else:
                kept.append(violation)
        results[rule] = kept
    paid = sorted(d for d in debts if d[0] in results and d not in seen)
    return known, paid


def report(results, stats, quiet, out=None):
    """Print the violations grouped by rule, then a summary; return the exit status."""
    out = out or sys.stdout
    if not any(results.values()):
        if not quiet:
            print(f"check_layers: {stats['units']} units, {stats['includes']} includes, "
                  + ", ".join(PASS_PHRASES[rule] for rule in RULES if rule in results), file=out)
        return 0
    for rule in (rule for rule in RULES if results.get(rule)):
        print(f"== {rule} ({len(results[rule])}) ==\n" + "\n".join(results[rule]), file=out)
    counts = {rule: len(found) for rule, found in results.items()}
    if "layers" in counts:
        counts["layers"] -= stats["unknown_layers"]
    summary = [f"{counts[rule]} {SUMMARY_LABELS[rule]}" for rule in RULES if rule in counts]
    summary += [f"{stats['unknown_layers']} unknown layers"] if stats["unknown_layers"] else []
    print("check_layers: " + ", ".join(summary), file=out)
    return 1


SELF_TEST_TREE = {  # path -> text; what each file breaks is marked
    "server/common/util.hpp": '/* #include "bake/y.hpp"\n#include "bake/y.hpp" */\n'
                              '#include "bake/x.hpp"\n',  # upward (only line 3; the rest is a comment)
    "server/io/reader.cpp": '#include "cl/dev.hpp"\n',  # sideways
    "server/cl/dev.hpp": "#include <CL/opencl.hpp>\nint n = 1'000; // ' \" /*\n",
    "server/bake/x.hpp": '#include "y.hpp"\n',  # cycle x <-> y
    "server/bake/x.cpp": '#include "x.hpp"\nauto s = R"k(\n#include <OpenImageIO/imageio.h>\n)k";\n',
    "server/bake/y.hpp": "#pragma once\n",
    "server/bake/y.cpp": '#include <CL/cl.h>\n#include "bake/x.hpp"\n',  # cycle; OpenCL outside cl
    "server/service/big.cpp": "//\n" * (MAX_LINES + 1),  # too long
    "server/service/at_limit.cpp": "//\n" * MAX_LINES,
    "server/service/api.cpp": '#include <httplib.h>\n#include "api.hpp"\n',  # server -> client
    "server/extra/z.hpp": "#pragma once\n",  # unknown layer
    "client/api.hpp": '#include <httplib.h>\n#include "common/util.hpp"\n',  # client -> server
    "client/python/long.py": "#\n" * (MAX_LINES + 5),  # too long
    "client/blender/skipped.h": '#include "common/util.hpp"\n',  # not scanned: Python folder
}
SELF_TEST_EXPECT = {  # rule -> how each violation it must report starts; nothing else may be reported
    "cycles": ["cycle of 2 units: server/bake/x, server/bake/y\n    server/bake/x.hpp:1: server/bake/x"
               " -> server/bake/y\n    server/bake/y.cpp:2: server/bake/y -> server/bake/x"],
    "layers": ["server/extra: unknown layer", "server/common/util.hpp:3: upward include",
               "server/io/reader.cpp:1: sideways include", "server/service/api.cpp:2: include of client/api",
               "client/api.hpp:2: include outside its stack of server/common/util.hpp"],
    "thirdparty": ["server/bake/y.cpp:1: <CL/cl.h> belongs only under server/cl"],
    "length": [f"server/service/big.cpp: {MAX_LINES + 1} lines", f"client/python/long.py: {MAX_LINES + 5}"],
}
SELF_TEST_BROKEN = ("server/common/util.hpp", "server/io/reader.cpp", "server/bake/y.cpp", "client/api.hpp",
                    "server/service/big.cpp", "server/service/api.cpp", "server/extra", "client/python")


def self_test():
    """Check every rule on a small broken tree under /tmp, then that the tree passes once fixed."""
    failures = []
    with tempfile.TemporaryDirectory(prefix="check_layers_") as tmp:
        root = Path(tmp)
        for path, text in SELF_TEST_TREE.items():
            (root / path).parent.mkdir(parents=True, exist_ok=True)
            (root / path).write_text(text)
        results, stats = run_checks(root, RULES)
        for rule, wanted in SELF_TEST_EXPECT.items():
            got = results[rule]
            if len(got) != len(wanted) or not all(any(g.startswith(w) for g in got) for w in wanted):
                failures.append(f"{rule}: expected {wanted}, got {got}")
        with open(os.devnull, "w") as devnull:
            if report(results, stats, quiet=True, out=devnull) != 1:
                failures.append("the broken tree did not fail")
        debts = {("cycles", "cycle of 2 units: server/bake/x, server/bake/y"),
                 ("length", "server/service/big.cpp"), ("length", "server/gone.cpp")}
        settled = {rule: list(found) for rule, found in results.items()}
        known, paid = settle_debts(settled, debts)
        if len(known) != 2 or paid != [("length", "server/gone.cpp")] or settled["cycles"] or \
                len(settled["length"]) != 1:
            failures.append(f"debts: known {known}, paid {paid}, left {settled}")
        for path in SELF_TEST_BROKEN:
            shutil.rmtree(root / path) if (root / path).is_dir() else (root / path).unlink()
        results, stats = run_checks(root, RULES)
        if any(results.values()) or (stats["units"], stats["includes"]) != (4, 2):
            failures.append(f"the fixed tree reported {results} and {stats}")
    for failure in failures:
        print(f"self-test FAILED: {failure}")
    print(f"check_layers self-test: {'FAILED' if failures else 'ok'}")
    return 1 if failures else 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("root", nargs="?", type=Path, default=Path(__file__).resolve().parent.parent)
    parser.add_argument("--rule", action="append", choices=RULES, help="run only this rule (repeatable)")
    parser.add_argument("--quiet", action="store_true", help="print nothing when everything passes")
    parser.add_argument("--self-test", action="store_true", help="check the checker on a synthetic tree")
    parser.add_argument("--debts", type=Path, help="known violations, shown but not failed")
    args = parser.parse_args(argv)
    if args.self_test:
        return self_test()
    root = args.root.resolve()
    if not any((root / r).is_dir() for r in SCAN_ROOTS):
        print(f"check_layers: {root} has neither server/ nor client/", file=sys.stderr)
        return 2
    results, stats = run_checks(root, args.rule or RULES)
    if stats["unresolved"] and not args.quiet:
        print(f"check_layers: note: {len(stats['unresolved'])} quoted includes not found, left out of "
              f"the graph (e.g. {stats['unresolved'][0]})", flush=True)
    known, paid = settle_debts(results, read_debts(args.debts)) if args.debts else ([], [])
    if known and not args.quiet:
        print(f"== known debts ({len(known)}, {args.debts}) ==\n" + "\n".join(known))
    for rule, key in paid:
        print(f"check_layers: paid debt, remove its line from {args.debts}: {rule} | {key}")
    return max(report(results, stats, args.quiet), 1 if paid else 0)


if __name__ == "__main__":
    sys.exit(main())
