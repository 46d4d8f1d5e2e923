#!/usr/bin/env python3
"""Field-log evaluation (issue 13): every case of tests/python/fieldlogs.py
through the installed magcal.fit, against its truth.

    OMP_NUM_THREADS=1 python bench/field_logs.py            # 10 runs per case
    OMP_NUM_THREADS=1 python bench/field_logs.py --quick    # 3 runs, a subset
    python bench/field_logs.py --runs 5 --case spikes --json out.json

Per case it prints a markdown table, one row per fit: median and worst RMS
heading error over the tilted test attitudes (aligned: the best rotation
between calibrated and true vectors removed, magcal's definition; unaligned:
as cal.apply() returns them), the verdicts, how many fits raised
CalibrationWarning, predicted / actual (aligned) heading error, the recall of
the injected bad rows in diagnostics["outlier_rows"] (n/a while that key does
not exist) and the median fit time. docs/field_logs.md defines the cases.
Options a magcal build does not have (outliers="none") are skipped.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, Dict, List

os.environ.setdefault("OMP_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

import numpy as np  # noqa: E402

import fieldlogs as fl  # noqa: E402
import magcal  # noqa: E402

#: predicted / actual is left out where the actual error is below this (deg):
#: a fit against itself (the whole real recordings) has actual ~0.
MIN_ACTUAL = 0.005

QUICK_CASES = (
    "clean tumble, symmetric K",
    "spikes 5 %",
    "saturated row",
    "axis glitches 5 %",
    "motor disturbance",
    "clipping",
    "AR(1) noise + drift",
    "turntable, z noise 3x",
    "real + spikes 5 %",
    "real cut: cap",
)


def git_label() -> str:
    try:
        rev = subprocess.run(["git", "-C", str(HERE.parent), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(HERE.parent), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
        return rev + (" (checkout modified)" if dirty else "")
    except Exception:
        return "unknown"


def fmt(x: float, nd: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if abs(x) >= 100:
        return f"{x:.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.{nd}f}"


def case_group(runs: List[fl.Run]) -> str:
    """The group of the runs' case (the whole real recordings are scored
    against a fit of themselves: no predicted / actual there)."""
    try:
        return fl.case(runs[0].case).group
    except (IndexError, KeyError):
        return ""


def med(v: List[float]) -> float:
    v = [x for x in v if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else float("nan")


def worst(v: List[float]) -> float:
    v = [x for x in v if x is not None and math.isfinite(x)]
    if not v:
        return float("nan")
    return float(max(v))


def lowest(v: List[float]) -> float:
    v = [x for x in v if x is not None and math.isfinite(x)]
    return float(min(v)) if v else float("nan")


def verdicts(runs: List[fl.Run]) -> str:
    c = Counter(r.verdict for r in runs)
    return ", ".join(f"{k} {n}" for k, n in sorted(c.items(), key=lambda kv: -kv[1]))


def seeds_for(case: fl.Case, runs: int) -> List[int]:
    if case.group == "real-clean":
        return list(range(len(fl.available_recordings())))
    if case.group.startswith("real"):
        # every recording at least once (round-robin over fl.available_recordings()).
        return list(range(max(runs, len(fl.available_recordings()))))
    return list(range(1, runs + 1))


def run_case(case: fl.Case, runs: int) -> Dict[str, Any]:
    fits = fl.available_fits(case.fits)
    skipped_fits = sorted(set(case.fits) - set(fits))
    out: Dict[str, List[fl.Run]] = {k: [] for k in fits}
    skipped = 0
    for seed in seeds_for(case, runs):
        log = case.make(seed)
        if log is None:
            skipped += 1
            continue
        for label, (method, opts) in fits.items():
            out[label].append(fl.fit_and_score(case.name, label, log, method, opts))
    return {"case": case, "runs": out, "skipped_logs": skipped, "skipped_fits": skipped_fits}


def ratio_to_best(res: Dict[str, Any]) -> Dict[str, float]:
    """auto / min(sphere, full) per log (the cut and coverage cases)."""
    r = res["runs"]
    if not {"auto", "sphere (hard iron)", "full"} <= set(r):
        return {}
    q = []
    for a, s, f in zip(r["auto"], r["sphere (hard iron)"], r["full"]):
        best = min(s.heading_aligned, f.heading_aligned)
        if math.isfinite(best) and best > 0 and math.isfinite(a.heading_aligned):
            q.append(a.heading_aligned / best)
    if not q:
        return {}
    return {"median": med(q), "worst": worst(q), "over_1.1": sum(x > 1.1 for x in q), "n": len(q)}


def print_case(res: Dict[str, Any]) -> None:
    case: fl.Case = res["case"]
    print(f"\n### {case.name}\n")
    print(f"{case.description}. Target: {case.target}.\n")
    print("| fit | runs | aligned med | aligned worst | unaligned med | unaligned worst | verdicts | warned | pred/actual med | recall med (min) | false outl. med | ms med |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, runs in res["runs"].items():
        if not runs:
            continue
        al = [r.heading_aligned for r in runs]
        un = [r.heading_unaligned for r in runs]
        ratio = [] if case_group(runs) == "real-clean" else [
            r.predicted / r.heading_aligned for r in runs if r.heading_aligned > MIN_ACTUAL and math.isfinite(r.predicted)]
        rec = [r.recall for r in runs]
        rec_s = "n/a" if not any(math.isfinite(x) for x in rec) else f"{fmt(med(rec))} ({fmt(lowest(rec))})"
        errors = sum(r.verdict == "error" for r in runs)
        print(
            f"| {label} | {len(runs)}{f' ({errors} refused)' if errors else ''} | {fmt(med(al))} | {fmt(worst(al))} | {fmt(med(un))} | {fmt(worst(un))} | "
            f"{verdicts(runs)} | {sum(r.warned for r in runs)} | {fmt(med(ratio))} | {rec_s} | {fmt(med([r.false_outliers for r in runs]), 3)} | "
            f"{fmt(1000 * med([r.seconds for r in runs]), 1)} |"
        )
    q = ratio_to_best(res)
    if q:
        print(f"\nauto / better of (sphere, full), aligned: median {fmt(q['median'])}, worst {fmt(q['worst'])}, {q['over_1.1']} of {q['n']} above 1.1.")
    if res["skipped_logs"]:
        print(f"\n{res['skipped_logs']} log(s) skipped (cut kept < 150 rows or no shared data).")
    if res["skipped_fits"]:
        print(f"\nNot in this build: {', '.join(res['skipped_fits'])}.")
    auto = res["runs"].get("auto", [])
    reasons = Counter(r.reason for r in auto if r.verdict != "good")
    if reasons:
        top = reasons.most_common(1)[0][0]
        print(f"\nauto, most common non-good reason: \"{top[:200]}\"")


def summary(results: List[Dict[str, Any]]) -> None:
    print("\n## Summary (auto)\n")
    print("| case | runs | aligned med / worst (deg) | unaligned med / worst | non-good | pred/actual med | recall med | target |")
    print("|---|---|---|---|---|---|---|---|")
    for res in results:
        runs = res["runs"].get("auto", [])
        if not runs:
            continue
        al = [r.heading_aligned for r in runs]
        un = [r.heading_unaligned for r in runs]
        ratio = [] if case_group(runs) == "real-clean" else [
            r.predicted / r.heading_aligned for r in runs if r.heading_aligned > MIN_ACTUAL and math.isfinite(r.predicted)]
        ng = sum(r.verdict != "good" for r in runs)
        dg = sum(r.verdict == "degenerate" for r in runs)
        rec = med([r.recall for r in runs])
        extra = ""
        q = ratio_to_best(res)
        if q:
            extra = f"; auto/best med {fmt(q['median'])}, worst {fmt(q['worst'])}"
        print(
            f"| {res['case'].name} | {len(runs)} | {fmt(med(al))} / {fmt(worst(al))} | {fmt(med(un))} / {fmt(worst(un))} | "
            f"{ng}{f' ({dg} degenerate)' if dg else ''} | {fmt(med(ratio))} | {fmt(rec)} | {res['case'].target}{extra} |"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 runs of a subset of the cases")
    ap.add_argument("--runs", type=int, default=None, help="runs per case (default 10, --quick 3)")
    ap.add_argument("--case", action="append", default=[], help="only cases whose name contains this (repeatable)")
    ap.add_argument("--json", type=Path, default=None, help="write every run as JSON here")
    ap.add_argument("--label", default=None, help="what the run is labelled with (default: git commit of this checkout)")
    a = ap.parse_args(argv)
    runs = a.runs or (3 if a.quick else 10)
    cases = fl.CASES
    if a.quick:
        cases = [c for c in cases if c.name in QUICK_CASES]
    if a.case:
        cases = [c for c in cases if any(s in c.name for s in a.case)]
    label = a.label or git_label()
    print(f"# Field logs: magcal {magcal.__version__}, {label}, {runs} runs per case, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")
    print(f"\nmagcal from {Path(magcal.__file__).parent}; shared recordings: {', '.join(fl.available_recordings()) or 'none'}")
    t0 = time.perf_counter()
    results = []
    for c in cases:
        res = run_case(c, runs)
        results.append(res)
        print_case(res)
        sys.stdout.flush()
    summary(results)
    print(f"\n{time.perf_counter() - t0:.0f} s in all.")
    if a.json:
        a.json.write_text(json.dumps({
            "label": label,
            "magcal_version": magcal.__version__,
            "runs_per_case": runs,
            "fit_options": sorted(magcal.fit_options()),
            "runs": [r.as_dict() for res in results for rs in res["runs"].values() for r in rs],
        }, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
