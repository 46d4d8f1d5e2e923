#!/usr/bin/env python3
"""Markdown tables with ratios from one magcal_bench run.

    build/bench/magcal_bench --benchmark_format=json > bench.json
    python3 bench/summarize_throughput.py bench.json

Every ratio compares figures of the same run (same binary, same load).
"""
import json
import re
import sys


def load(path):
    with open(path) as f:
        doc = json.load(f)
    rows = {}
    for b in doc["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
            continue
        rows[b["name"]] = b
    return doc.get("context", {}), rows


def ips(b):
    return b.get("items_per_second", float("nan"))


UNIT = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def cpu_ips(b):
    """Items per CPU second (for one thread; robust to other processes' load)."""
    u = UNIT[b["time_unit"]]
    measured = b["real_time"] if "real_time" in b["name"] else b["cpu_time"]
    items_per_iter = ips(b) * measured * u
    return items_per_iter / (b["cpu_time"] * u) if b["cpu_time"] > 0 else float("nan")


def fitness_table(rows):
    out = ["| path | scalar | threads | ns/plane (wall) | M planes/s (wall) | x reference | batched / one |"
           " ns/plane (CPU) | x reference (CPU) |",
           "|---|---|---|---|---|---|---|---|---|"]
    pat = re.compile(r"BM_(\w+)<(\w+)>/real_time/threads:(\d+)")
    got = {}
    for name, b in rows.items():
        m = pat.fullmatch(name)
        if m:
            got[(m.group(1), m.group(2), int(m.group(3)))] = (ips(b), cpu_ips(b))
    labels = {"Reference10x10": "10x10 reference", "FastOne": "fast, one plane per call",
              "FastBatch": "fast, batched (4096)", "PaperFitnessBatch": "paper fitness, batched"}
    for scalar in ("double", "float"):
        for threads in sorted({k[2] for k in got}):
            ref = got.get(("Reference10x10", scalar, threads), (None, None))
            one = got.get(("FastOne", scalar, threads), (None, None))
            for key, label in labels.items():
                vv = got.get((key, scalar, threads))
                if vv is None:
                    continue
                v, c = vv
                xr = f"{v / ref[0]:.0f}x" if ref[0] and key != "Reference10x10" else "1"
                bo = f"{v / one[0]:.2f}x" if one[0] and key in ("FastBatch", "PaperFitnessBatch") else ""
                if threads == 1:
                    xc = f"{c / ref[1]:.0f}x" if ref[1] and key != "Reference10x10" else "1"
                    cc = f"{1e9 / c:.1f}"
                else:
                    xc = cc = ""
                out.append(f"| {label} | {scalar} | {threads} | {1e9 / v:.1f} | {v / 1e6:.1f} | {xr} | {bo} |"
                           f" {cc} | {xc} |")
    return "\n".join(out)


def ga_table(rows):
    out = ["| preset | threads | wall ms | CPU ms (calling thread) | evaluations/s (M, wall) | "
           "x paper on 1 thread (wall) |", "|---|---|---|---|---|---|"]
    pat = re.compile(r"BM_GA/(\d)/(\d)/real_time")
    got = {}
    for name, b in rows.items():
        m = pat.fullmatch(name)
        if m:
            got[(int(m.group(1)), int(m.group(2)))] = b
    base = got.get((1, 1))
    for (paper, threads), b in sorted(got.items(), key=lambda kv: (-kv[0][0], kv[0][1])):
        ms = b["real_time"] if b["time_unit"] == "ms" else b["real_time"] / 1e6
        base_ms = base["real_time"] if base else float("nan")
        cpu = b["cpu_time"] * UNIT[b["time_unit"]] * 1e3
        out.append(f"| {'paper (400 x 600)' if paper else 'fast (60 x 80)'} | {threads} | {ms:.2f} | {cpu:.2f} | "
                   f"{ips(b) / 1e6:.1f} | {base_ms / ms:.2f} |")
    return "\n".join(out)


def acc_table(rows):
    out = ["| N | add() ns/sample | add_rows ns/sample | add_rows M samples/s | add_rows / add speed-up | "
           "state bytes |", "|---|---|---|---|---|---|"]
    pat = re.compile(r"BM_Accumulate/(\d+)/(\d)")
    got = {}
    for name, b in rows.items():
        m = pat.fullmatch(name)
        if m:
            got[(int(m.group(1)), int(m.group(2)))] = b
    for n in sorted({k[0] for k in got}):
        a, r = got.get((n, 0)), got.get((n, 1))
        if not (a and r):
            continue
        out.append(f"| {n:.0e} | {1e9 / ips(a):.2f} | {1e9 / ips(r):.2f} | {ips(r) / 1e6:.1f} | "
                   f"{ips(r) / ips(a):.2f}x | {int(r.get('state_bytes', 0))} |")
    return "\n".join(out)


def fit_table(rows):
    names = ["minmax", "sphere", "li-griffiths", "als", "ga", "ga-scale-free", "auto"]
    pat = re.compile(r"BM_Fit/(\d)/(\d+)")
    got = {}
    for name, b in rows.items():
        m = pat.fullmatch(name)
        if m:
            got[(int(m.group(1)), int(m.group(2)))] = b
    ns = sorted({k[1] for k in got})
    out = ["| method | " + " | ".join(f"N = {n} (CPU ms)" for n in ns) + " |", "|---" * (len(ns) + 1) + "|"]
    for i, name in enumerate(names):
        cells = []
        for n in ns:
            b = got.get((i, n))
            cells.append("" if b is None else f"{b['cpu_time'] * UNIT[b['time_unit']] * 1e3:.3f}")
        if any(cells):
            out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main():
    ctx, rows = load(sys.argv[1])
    print(f"Load average at start: {ctx.get('load_avg', '?')}, {ctx.get('num_cpus', '?')} CPUs\n")
    for title, fn in (("Plane fitness evaluations", fitness_table), ("Paper GA", ga_table),
                      ("J^T J accumulation (streamed in 4096-sample chunks)", acc_table),
                      ("End-to-end fits (fit_method, 1 thread)", fit_table)):
        print(f"### {title}\n\n{fn(rows)}\n")


if __name__ == "__main__":
    main()
