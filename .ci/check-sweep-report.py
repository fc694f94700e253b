#!/usr/bin/env python3
"""Checks a `dreamr sweep report` of co-simulation sweeps against the sweeps' own results.

usage: check-sweep-report.py REPORT_DIR LABEL=SWEEP_DIR...

For every sweep: complete, every (method, alpha) row there with its episode count, the means
and success counts equal to those recomputed from results.jsonl, every episode a whole
co-simulation (steps, start and goal), at least one episode that reached the goal; and the
figures: one panel per sweep, one series per method in each.
"""
import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def fail(msg):
    print(f"check-sweep-report: {msg}", file=sys.stderr)
    sys.exit(1)


def close(a, b):
    return a is not None and b is not None and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


def mean(v):
    return sum(v) / len(v) if v else None


def main():
    if len(sys.argv) < 3:
        fail(__doc__)
    report = Path(sys.argv[1])
    sweeps = dict(arg.split("=", 1) for arg in sys.argv[2:])
    summary = json.loads((report / "summary.json").read_text())
    labels = [s["label"] for s in summary["sweeps"]]
    if labels != list(sweeps):
        fail(f"sweeps {labels}, expected {list(sweeps)}")
    for info in summary["sweeps"]:
        label, cfg = info["label"], info["config"]
        if not info["complete"]:
            fail(f"{label}: incomplete")
        results = [json.loads(l) for l in (Path(sweeps[label]) / "results.jsonl").read_text().splitlines()]
        n_tasks = len(cfg["methods"]) * len(cfg["alphas"]) * cfg["episodes"]
        if len(results) != n_tasks or info["results"] != n_tasks:
            fail(f"{label}: {len(results)} results, {info['results']} reported, {n_tasks} tasks")
        for r in results:
            c = r.get("cosim")
            if not c or r["steps"] < 1 or len(c["start"]) != 2:
                fail(f"{label}: not a co-simulated episode: {r}")
        if not any(r["success"] for r in results):
            fail(f"{label}: no episode reached the goal")
        rows = [row for row in summary["rows"] if row["sweep"] == label]
        if len(rows) != len(cfg["methods"]) * len(cfg["alphas"]):
            fail(f"{label}: {len(rows)} rows")
        for row in rows:
            mine = [r for r in results
                    if r["method"] == row["method"] and r["beta"] == row["beta"] and r["alpha"] == row["alpha"]]
            ok = [r for r in mine if r["success"]]
            if row["episodes"] != cfg["episodes"] or len(mine) != row["episodes"] or len(ok) != row["successes"]:
                fail(f"{label}: counts of {row}")
            want = {
                "energy_mean": mean([r["energy"] for r in ok]),
                "time_mean_s": mean([r["time"] for r in ok]),
                "hops_attempted_mean": mean([r["hops_attempted"] for r in mine]),
                "replans_mean": mean([r["replans"] for r in mine]),
            }
            for k, v in want.items():
                if v is None and row[k] is None:
                    continue
                if not close(row[k], v):
                    fail(f"{label} {row['method']} {row['beta']} alpha {row['alpha']}: {k} {row[k]}, results say {v}")
        print(f"{label}: {len(results)} episodes, "
              + ", ".join(f"{r['method']}{'' if r['beta'] is None else ' ' + str(r['beta'])} "
                          f"{r['successes']}/{r['episodes']} reached the goal" for r in rows))
    ns = {"s": "http://www.w3.org/2000/svg"}
    svg = ET.parse(report / "tradeoff.svg").getroot()
    panels = svg.findall("s:g[@class='panel']", ns)
    if len(panels) != len(sweeps):
        fail(f"tradeoff.svg: {len(panels)} panels for {len(sweeps)} sweeps")
    for p, info in zip(panels, summary["sweeps"]):
        series = p.findall("s:g[@class='series']", ns)
        if len(series) != len(info["config"]["methods"]):
            fail(f"tradeoff.svg: {len(series)} series in {info['label']}'s panel")
    if any(m["beta"] is not None for s in summary["sweeps"] for m in s["config"]["methods"]):
        ET.parse(report / "hops.svg")
    print(f"check-sweep-report: {report} agrees with its sweeps")


if __name__ == "__main__":
    main()
