"""Per-step timing of SUMO's Python clients, for benches/compare.rs.

Usage: python bench_py.py <traci|libsumo> <step|getters|subs> <sumo binary> <config> <warmup s> <steps>

Reads position, speed, route edges and route index of every vehicle each step, either with one
getter call per value ("getters") or with an all-vehicles context subscription ("subs"); "step"
only advances the simulation (SUMO alone). Prints one JSON line: per-step seconds, mean running
vehicles, peak RSS of this process and of a SUMO child (kB).
"""
import json
import resource
import sys
import time

backend, mode, sumo_bin, cfg, warmup, steps = sys.argv[1:7]
warmup, steps = float(warmup), int(steps)
if backend == "libsumo":
    import libsumo as traci
else:
    import traci
import traci.constants as tc

VARS = [tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_EDGES, tc.VAR_ROUTE_INDEX]

traci.start([sumo_bin, "-c", cfg, "--no-step-log", "--no-warnings"])
traci.simulationStep(warmup)
if mode == "subs":
    traci.simulation.subscribeContext("", tc.CMD_GET_VEHICLE_VARIABLE, 1e9, VARS)
times, counts, checksum = [], [], 0.0
for _ in range(steps):
    t0 = time.perf_counter()
    traci.simulationStep()
    if mode == "getters":
        v = traci.vehicle
        data = [(v.getPosition(i), v.getSpeed(i), v.getRoute(i), v.getRouteIndex(i)) for i in v.getIDList()]
        n = len(data)
        checksum += sum(d[1] for d in data)
    elif mode == "subs":
        data = traci.simulation.getContextSubscriptionResults("")
        n = len(data)
        checksum += sum(d[tc.VAR_SPEED] for d in data.values())
    else:
        n = traci.vehicle.getIDCount()
    times.append(time.perf_counter() - t0)
    counts.append(n)
traci.close()
times.sort()
print(json.dumps({
    "median_s": times[len(times) // 2],
    "p90_s": times[int(len(times) * 0.9)],
    "vehicles": sum(counts) / len(counts),
    "self_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
    "child_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss,
    "checksum": checksum,
}))
