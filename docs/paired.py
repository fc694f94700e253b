#!/usr/bin/env python3
"""Paired comparisons of a sweep's methods against one reference method.

Every method of a sweep flies the same episodes with the same seeds (common random numbers), so
the difference between two methods is best measured episode by episode. For each alpha and each
method, over the episodes where both it and the reference reached the goal: the mean energy and
time relative to the reference's (100 * (mean_m / mean_ref - 1), %) with the standard error of
the paired per-episode difference, in the same units; and each side's successes.

    python3 docs/paired.py SWEEP_DIR [--ref hhp:0.75]

SWEEP_DIR is a `dreamr sweep run --out` directory (its results.jsonl). Prints a Markdown table.
"""
import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path


def key(line):
    return "direct" if line["method"] == "direct" else (
        "rhc" if line["method"] == "rhc" else f"hhp:{line['beta']:g}")


def label(k):
    return {"direct": "direct flight", "rhc": "RHC"}.get(k) or f"HHP, β = {k.split(':')[1]}"


def mean_se(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, float("nan")
    var = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, math.sqrt(var / n)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--ref", default="hhp:0.75", help="reference method: hhp:BETA, rhc or direct")
    a = ap.parse_args()
    path = a.sweep / "results.jsonl"
    if not path.exists():
        sys.exit(f"{path}: missing (is the sweep complete? `dreamr sweep run` writes it at the end)")
    runs = defaultdict(dict)  # (method, alpha) -> episode -> line
    for text in path.read_text().splitlines():
        line = json.loads(text)
        runs[(key(line), line["alpha"])][line["episode"]] = line
    alphas = sorted({al for _, al in runs})
    methods = []
    for m, _ in runs:
        if m not in methods:
            methods.append(m)
    if not any(m == a.ref for m in methods):
        sys.exit(f"reference {a.ref} is not in the sweep (methods: {', '.join(methods)})")
    print(f"| alpha | method | successes (method / {label(a.ref)}) | pairs | energy vs ref, % (se) | time vs ref, % (se) |")
    print("|---|---|---|---|---|---|")
    for al in alphas:
        ref = runs[(a.ref, al)]
        for m in methods:
            if m == a.ref:
                continue
            mine = runs[(m, al)]
            both = [e for e in mine if e in ref and mine[e]["success"] and ref[e]["success"]]
            if not both:
                continue
            cells = []
            for metric in ("energy", "time"):
                ref_mean = sum(ref[e][metric] for e in both) / len(both)
                d, se = mean_se([mine[e][metric] - ref[e][metric] for e in both])
                cells.append(f"{100 * d / ref_mean:+.1f} ({100 * se / ref_mean:.1f})")
            succ = f"{sum(l['success'] for l in mine.values())} / {sum(l['success'] for l in ref.values())}"
            print(f"| {al:g} | {label(m)} | {succ} | {len(both)} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
