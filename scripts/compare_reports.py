"""Paired differences of one method between two `hoigen evaluate` reports of the same protocol.

Two reports made with the same clips, samples and seed draw the same starts and random streams, so
their per-sample metrics pair up (as the methods within one report do): this prints B - A for each
paired metric with a bootstrap 95 % interval, and both reports' FD (with the paired jackknife interval
where both reports were made with ``--fd-interval``). Use it to compare weights
(``--weights``) that one report cannot hold side by side.

Usage: python scripts/compare_reports.py REPORT_A REPORT_B [--method hoigen] [--method-b NAME]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hoigen.eval.fd_interval import paired_jackknife
from hoigen.eval.protocol import paired_differences


def load(report: Path) -> dict:
    path = report / "report.json" if report.is_dir() else report
    return json.loads(path.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--method", default="hoigen", help="the method of report A (and of B by default)")
    ap.add_argument("--method-b", default=None, help="the method of report B")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    ra, rb = load(args.a), load(args.b)
    ma, mb = args.method, args.method_b or args.method
    pa, pb = ra["per_clip"][ma], rb["per_clip"][mb]
    print(f"B - A: {args.b} ({mb}) minus {args.a} ({ma}), paired by clip and sample")
    print(f"{'metric':<22}{'A':>10}{'B':>10}{'B - A':>10}   95 % interval")
    # paired_differences pairs "method - hoigen": A stands in as hoigen, B as the method
    diffs = paired_differences({"hoigen": pa, "b": pb}, ["b"], args.seed)["b"]
    for key, d in diffs.items():
        a = np.concatenate([np.asarray(v.get(key, []), float) for v in pa.values()])
        b = np.concatenate([np.asarray(v.get(key, []), float) for v in pb.values()])
        print(
            f"{key:<22}{np.nanmean(a):>10.3f}{np.nanmean(b):>10.3f}{d['diff']:>+10.3f}"
            f"   {d['low']:+.3f} to {d['high']:+.3f}"
        )
    ja, jb = ra["methods"][ma].get("FD_jackknife"), rb["methods"][mb].get("FD_jackknife")
    for name in ("FD", "FD_1"):
        fa, fb = ra["methods"][ma].get(name), rb["methods"][mb].get(name)
        if fa is None or fb is None:
            continue
        if name == "FD" and ja and jb and len(ja["replicates"]) == len(jb["replicates"]):
            d = paired_jackknife(jb, ja)  # the jackknife over the sample index, paired by sample
            ci = f"{d['low']:+.3f} to {d['high']:+.3f}"
            print(f"{name:<22}{fa:>10.2f}{fb:>10.2f}{d['diff']:>+10.2f}   {ci}")
        else:
            print(f"{name:<22}{fa:>10.2f}{fb:>10.2f}{fb - fa:>+10.2f}   (one value per report)")
    da, db = ra["methods"][ma].get("FD_detail", {}), rb["methods"][mb].get("FD_detail", {})
    for phase in ("approach", "interaction", "leave"):
        key = f"all/{phase}"
        if key in da and key in db:
            print(f"FD {phase:<19}{da[key]:>10.2f}{db[key]:>10.2f}{db[key] - da[key]:>+10.2f}")


if __name__ == "__main__":
    main()
