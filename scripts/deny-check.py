#!/usr/bin/env python3
"""The licence, source and wildcard checks of deny.toml, from `cargo metadata`.

CI runs this on every change: cargo-deny itself takes longer to build than CI's budget allows
on a fresh machine (scripts/test.sh also runs it where it is installed). Same rules as
cargo-deny's `licenses`, `sources` and `bans` (wildcards; duplicate versions are listed, not
fatal): every dependency's SPDX expression must be satisfiable with the allowed licences,
every package must come from crates.io or the workspace, and no workspace member may depend
on a registry crate by `*`. Exits 1 naming each offender.
"""
import json
import re
import subprocess
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

CRATES_IO = "registry+https://github.com/rust-lang/crates.io-index"


def tokens(expr):
    """SPDX tokens: ( ) AND OR WITH and licence ids; the legacy `/` means OR."""
    return re.findall(r"\(|\)|[A-Za-z0-9.+:-]+", expr.replace("/", " OR "))


def satisfiable(expr, allowed):
    """Whether the SPDX expression holds with the allowed ids (WITH joins an exception)."""
    toks = tokens(expr)
    pos = 0

    def term():
        nonlocal pos
        if pos >= len(toks):
            raise ValueError(f"expression ends early: {expr!r}")
        tok = toks[pos]
        pos += 1
        if tok == "(":
            value = disjunction()
            if pos >= len(toks) or toks[pos] != ")":
                raise ValueError(f"unbalanced parentheses: {expr!r}")
            pos += 1
            return value
        if pos + 1 < len(toks) and toks[pos] == "WITH":
            pos += 2
            return f"{tok} WITH {toks[pos - 1]}" in allowed
        return tok in allowed

    def conjunction():
        nonlocal pos
        value = term()
        while pos < len(toks) and toks[pos] == "AND":
            pos += 1
            value = term() and value
        return value

    def disjunction():
        nonlocal pos
        value = conjunction()
        while pos < len(toks) and toks[pos] == "OR":
            pos += 1
            value = conjunction() or value
        return value

    value = disjunction()
    if pos != len(toks):
        raise ValueError(f"unexpected {toks[pos]!r} in {expr!r}")
    return value


def main():
    root = Path(__file__).resolve().parent.parent
    rules = tomllib.loads((root / "deny.toml").read_text())
    allowed = set(rules["licenses"]["allow"])
    meta = json.loads(
        subprocess.run(
            ["cargo", "metadata", "--locked", "--format-version", "1", "--all-features"],
            cwd=root,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    )
    members = set(meta["workspace_members"])
    problems = []
    versions = defaultdict(set)
    for p in meta["packages"]:
        name = f"{p['name']} {p['version']}"
        if p["id"] in members:
            for d in p["dependencies"]:
                if d["req"] == "*" and d.get("path") is None:
                    problems.append(f"{name}: wildcard dependency on {d['name']}")
            continue
        versions[p["name"]].add(p["version"])
        if p["source"] != CRATES_IO:
            problems.append(f"{name}: source {p['source']} is not crates.io")
        licence = p.get("license")
        if not licence:
            problems.append(f"{name}: no SPDX licence expression")
            continue
        try:
            if not satisfiable(licence, allowed):
                problems.append(f"{name}: licence {licence!r} is not allowed by deny.toml")
        except ValueError as e:
            problems.append(f"{name}: {e}")
    dup = sorted(f"{n} ({', '.join(sorted(v))})" for n, v in versions.items() if len(v) > 1)
    packages = sum(1 for p in meta["packages"] if p["id"] not in members)
    print(f"deny-check: {packages} dependencies; {len(dup)} with several versions (warn): {'; '.join(dup)}")
    for line in problems:
        print(f"deny-check: error: {line}", file=sys.stderr)
    if problems:
        sys.exit(1)
    print("deny-check: licences, sources and wildcards ok")


if __name__ == "__main__":
    main()
