#!/usr/bin/env python3
"""dreamr's co-simulation against SUMO alone on the same scenario and time window.

Alternates `dreamr run --network NET --warmup W --minutes M` with `sumo -c NET.sumocfg --end
W+60*M` (the same seed and SUMO flags as `dreamr run` gives it) for ROUNDS rounds, and prints
per run and as medians: wall time, CPU time of each process (dreamr's own and its SUMO's,
apart), peak memory (VmHWM) of each process, and the ratios dreamr / SUMO alone.

CPU and memory of a running process are read from /proc every 0.1 s (the last reading before
it exits counts); SUMO alone runs under its own clock and `getrusage` of its exit, exact.

Usage (from the checkout, after `cargo build --release` and `dreamr networks build NET`):

    SUMO_HOME=... python3 docs/bench-city.py [--network sf-city] [--warmup 600] [--minutes 5]
        [--rounds 3] [--dreamr target/release/dreamr] [-- extra dreamr run args]
"""

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

TICK = os.sysconf("SC_CLK_TCK")


def proc_sample(pid):
    """(cpu seconds, VmHWM kB) of `pid`, or None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            stat = f.read()
        with open(f"/proc/{pid}/status") as f:
            status = f.read()
    except OSError:
        return None
    fields = stat[stat.rfind(")") + 2 :].split()
    cpu = (int(fields[11]) + int(fields[12])) / TICK
    hwm = next((int(l.split()[1]) for l in status.splitlines() if l.startswith("VmHWM:")), 0)
    return cpu, hwm


def descendants(pid):
    """Every process whose ancestry reaches `pid`."""
    parents = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        rest = stat[stat.rfind(")") + 2 :].split()
        parents[int(entry)] = int(rest[1])
    out = []
    for p in parents:
        q = p
        while q in parents and q not in (0, 1):
            q = parents[q]
            if q == pid:
                out.append(p)
                break
    return out


def comm(pid):
    try:
        with open(f"/proc/{pid}/comm") as f:
            return f.read().strip()
    except OSError:
        return ""


def run_dreamr(args, out_dir):
    cmd = [
        args.dreamr, "run", "--network", args.network, "--warmup", str(args.warmup),
        "--minutes", str(args.minutes), "--seed", str(args.seed), "--out", out_dir,
    ] + args.extra
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    own = (0.0, 0)
    sumo = {}
    while p.poll() is None:
        s = proc_sample(p.pid)
        if s:
            own = s
        for c in descendants(p.pid):
            if comm(c) == "sumo":
                s = proc_sample(c)
                if s:
                    sumo[c] = s
        time.sleep(0.1)
    wall = time.monotonic() - t0
    err = p.stderr.read().decode(errors="replace")
    if p.returncode != 0:
        sys.exit(f"dreamr run failed ({p.returncode}):\n{err}")
    s_cpu = sum(c for c, _ in sumo.values())
    s_hwm = max((h for _, h in sumo.values()), default=0)
    return {"wall": wall, "cpu": own[0], "rss_mb": own[1] / 1024, "sumo_cpu": s_cpu,
            "sumo_rss_mb": s_hwm / 1024}


def run_sumo(args, cfg, end):
    binary = os.path.join(os.environ["SUMO_HOME"], "bin", "sumo")
    cmd = [binary, "-c", cfg, "--end", str(end), "--seed", str(args.seed), "--no-step-log",
           "--duration-log.disable"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        sys.exit(f"sumo failed ({r.returncode}):\n{r.stderr.decode(errors='replace')}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    # ru_maxrss of RUSAGE_CHILDREN is the largest child so far: run SUMO alone first in a
    # process of its own for an exact figure.
    return {"wall": wall, "cpu": cpu, "rss_mb": after.ru_maxrss / 1024}


def sumo_peak(args, cfg, end):
    """SUMO alone's peak memory, exact: measured in a fresh child process."""
    code = (
        "import resource,subprocess,sys;"
        "subprocess.run(sys.argv[1:],stdout=subprocess.DEVNULL,stderr=subprocess.DEVNULL,check=True);"
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    binary = os.path.join(os.environ["SUMO_HOME"], "bin", "sumo")
    out = subprocess.run(
        [sys.executable, "-c", code, binary, "-c", cfg, "--end", str(end), "--seed",
         str(args.seed), "--no-step-log", "--duration-log.disable"],
        check=True, capture_output=True, text=True)
    return int(out.stdout.strip()) / 1024


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--network", default="sf-city")
    ap.add_argument("--warmup", type=float, default=600)
    ap.add_argument("--minutes", type=float, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dreamr", default="target/release/dreamr")
    ap.add_argument("--cache", default=os.environ.get("DREAMR_CACHE_DIR", ".dreamr"))
    ap.add_argument("extra", nargs="*", help="further `dreamr run` arguments (after --)")
    args = ap.parse_args()
    name = os.path.basename(args.network).removesuffix(".toml")
    cfg = os.path.join(args.cache, "networks", name, f"{name}.sumocfg")
    if not os.path.isfile(cfg):
        sys.exit(f"{cfg} not found: build it first with `dreamr networks build {args.network}`")
    end = args.warmup + 60 * args.minutes
    print(f"# {args.network}, SUMO time 0-{end:g} s (warm-up {args.warmup:g} s + "
          f"{args.minutes:g} min), seed {args.seed}, {args.rounds} alternated rounds; "
          f"load average {os.getloadavg()[0]:.1f}")
    print("round | dreamr wall s | dreamr cpu s | its sumo cpu s | sumo alone wall s | "
          "sumo alone cpu s | wall ratio (alone / dreamr = speed vs SUMO alone)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            first, second = (run_dreamr, run_sumo) if k % 2 == 0 else (run_sumo, run_dreamr)
            res = {}
            for f in (first, second):
                if f is run_dreamr:
                    res["d"] = run_dreamr(args, os.path.join(tmp, f"out{k}"))
                else:
                    res["s"] = run_sumo(args, cfg, end)
            d, s = res["d"], res["s"]
            rows.append((d, s))
            print(f"{k + 1} | {d['wall']:.1f} | {d['cpu']:.1f} | {d['sumo_cpu']:.1f} | "
                  f"{s['wall']:.1f} | {s['cpu']:.1f} | {s['wall'] / d['wall']:.2f}", flush=True)
        peak_alone = sumo_peak(args, cfg, end)
    med = lambda xs: statistics.median(xs)
    dw, sw = med([d["wall"] for d, _ in rows]), med([s["wall"] for _, s in rows])
    dc = med([d["cpu"] + d["sumo_cpu"] for d, _ in rows])
    sc = med([s["cpu"] for _, s in rows])
    print(f"median wall: dreamr {dw:.1f} s, sumo alone {sw:.1f} s: dreamr runs at "
          f"{sw / dw:.2f}x SUMO alone's speed (median of the rounds' ratios "
          f"{med([s['wall'] / d['wall'] for d, s in rows]):.2f})")
    print(f"median cpu: dreamr + its sumo {dc:.1f} s (dreamr alone "
          f"{med([d['cpu'] for d, _ in rows]):.1f} s), sumo alone {sc:.1f} s: ratio {dc / sc:.2f}")
    d_rss = max(d["rss_mb"] for d, _ in rows)
    print(f"peak memory: dreamr's process {d_rss:.0f} MB, its sumo "
          f"{max(d['sumo_rss_mb'] for d, _ in rows):.0f} MB, sumo alone {peak_alone:.0f} MB: "
          f"dreamr / sumo alone {d_rss / peak_alone:.2f}")


if __name__ == "__main__":
    main()
