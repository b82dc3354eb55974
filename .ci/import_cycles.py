#!/usr/bin/env python3
"""Fails when a module imports one that imports it back (file level, `crate::` paths in code,
comments and test modules left out), in the host and the plugin SDK/nn crates.

A parent module's `mod.rs` and its children are not counted: the parent declares them."""
import os
import re
import sys

ROOTS = ["src", "plugins/sdk/src", "plugins/models/nn/src"]


def module_file(root, parts):
    path, best = root, None
    for part in parts:
        cand = os.path.join(path, part)
        if os.path.isfile(cand + ".rs"):
            best, path = cand + ".rs", cand
        elif os.path.isdir(cand):
            path = cand
            if os.path.isfile(os.path.join(cand, "mod.rs")):
                best = os.path.join(cand, "mod.rs")
        else:
            break
    return best


def code_of(text):
    text = text.split("#[cfg(test)]")[0]
    return "\n".join(line.split("//")[0] for line in text.splitlines())


def cycles(root):
    graph = {}
    for d, _, files in os.walk(root):
        for f in files:
            if f.endswith(".rs"):
                p = os.path.join(d, f)
                deps = set()
                for m in re.finditer(r"crate::((?:\w+::)*\w+)", code_of(open(p).read())):
                    t = module_file(root, m.group(1).split("::"))
                    if t and t != p:
                        deps.add(t)
                graph[p] = deps
    found = set()
    for a, deps in graph.items():
        for b in deps:
            if a not in graph.get(b, ()):
                continue
            parent = [x for x in (a, b) if x.endswith("mod.rs")]
            if any(other.startswith(os.path.dirname(pm)) for pm in parent for other in (a, b) if other != pm):
                continue
            found.add(tuple(sorted((a, b))))
    return sorted(found)


bad = [c for r in ROOTS for c in cycles(r)]
for a, b in bad:
    print(f"import cycle: {a} <-> {b}")
sys.exit(1 if bad else 0)
