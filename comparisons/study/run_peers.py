#!/usr/bin/env python3
"""Run the Python peers on every label image of a study set (issue 9, item 4).

Usage (the peers' venv, made by `comparisons/peers/setup.sh`):
    comparisons/.venv-peers/bin/python comparisons/study/run_peers.py SET_DIR [--only NAME,...] [--kinds simulated,analytic]

For each scene of `SET_DIR/set.json` and each of its label images (`labels_exact.tif`, and
`labels_segmented.tif` for simulated clusters) this runs, each in its own process so that timings
and peak memory are per run:
  1. `comparisons/peers/run_dw3d.py` — delaunay-watershed-3d 0.7.0 with its defaults
     (`min_distance` 3, the dithered point placement with seed 42, junction relocation on);
  2. `comparisons/peers/run_foambryo.py` — foambryo 0.7.0 on that mesh: the five angle methods
     and Variational for tensions, Laplace / WeightedLaplace / Variational for pressures (from
     the YoungDupre tensions, foambryo's default pipeline).
Results go to `SET_DIR/peers/<scene>__<input>/{mesh.rec, dw3d.json, foambryo.json}`; a folder
whose three files exist is skipped. `mechatlas study sweep` scores them like its own cases.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PEERS = HERE.parent / "peers"
TENSIONS = "YoungDupre,ProjectionYoungDupre,Lami,InvLami,LogLami,Variational"
PRESSURES = "Laplace,WeightedLaplace,Variational"


def run(cmd: list[str], log: Path) -> bool:
    with log.open("w") as f:
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT)
    return r.returncode == 0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("set_dir", type=Path)
    ap.add_argument("--only", help="comma-separated scene names")
    ap.add_argument("--kinds", default="simulated,analytic", help="scene kinds to run (default both)")
    args = ap.parse_args(argv)
    set_record = json.loads((args.set_dir / "set.json").read_text())
    only = set(args.only.split(",")) if args.only else None
    kinds = set(args.kinds.split(","))
    failures = 0
    for name in set_record["scenes"]:
        if only and name not in only:
            continue
        scene = json.loads((args.set_dir / "scenes" / name / "scene.json").read_text())
        if scene["kind"] not in kinds:
            continue
        inputs = [("exact", scene["labels_exact"])]
        if scene.get("labels_segmented"):
            inputs.append(("segmented", scene["labels_segmented"]))
        for input_name, labels in inputs:
            out = args.set_dir / "peers" / f"{name}__{input_name}"
            rec, dj, fj = out / "mesh.rec", out / "dw3d.json", out / "foambryo.json"
            if rec.exists() and dj.exists() and fj.exists():
                continue
            out.mkdir(parents=True, exist_ok=True)
            t = time.time()
            ok = run([sys.executable, str(PEERS / "run_dw3d.py"), str(args.set_dir / labels), "--out", str(rec), "--json", str(dj)], out / "dw3d.log")
            if ok:
                ok = run([sys.executable, str(PEERS / "run_foambryo.py"), str(rec), "--json", str(fj), "--method", TENSIONS, "--pressure", PRESSURES], out / "foambryo.log")
            failures += not ok
            print(f"{name} {input_name}: {'ok' if ok else 'FAILED (see ' + str(out) + '/*.log)'} in {time.time() - t:.1f} s", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
