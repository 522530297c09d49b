#!/usr/bin/env python3
"""Infer tensions and pressures on a multimaterial mesh with the Python peer foambryo 0.7.0, timed.

Run it with the peers' venv (created by `comparisons/peers/setup.sh`):

    comparisons/.venv-peers/bin/python comparisons/peers/run_foambryo.py MESH.rec --json OUT.json \
        [--method YoungDupre[,Lami,...]|all] [--pressure Variational[,Laplace,...]|all|none] \
        [--reference-tensions FILE --reference-pressures FILE]

The mesh is read by `foambryo.dcel_mesh_from_file` (a `.rec` from dw3d or any meshio file with the
`label1`/`label2` cell arrays). Each tension method runs through `foambryo.infer_tensions` with
foambryo's defaults (mean tension 1, chord angle reading, no wedge refusal, solver "auto"); each
pressure method through `foambryo.infer_pressures` on the tensions of the **first** tension method
listed (YoungDupre by default), exterior pressure 0. The default pair (YoungDupre, Variational) is
exactly `foambryo.infer_forces(mesh)`.

Output JSON (keys "a-b" with a < b; NaN written as null):

    {"tensions": {"0-1": 0.36, ...}, "pressures": {"0": 0.0, "1": 1.63, ...},
     "timings_s": {"load": ..., "tension:YoungDupre": ..., "pressure:Variational": ...},
     "tension_method": "YoungDupre", "pressure_method": "Variational",
     "methods": {"YoungDupre": {"tensions": {...}, "seconds": ..., "warnings": [...]}, ...},
     "pressure_methods": {"Variational": {"pressures": {...}, "seconds": ..., "warnings": [...]}, ...},
     "mesh": {...}, "reference_check": {...}}

The top-level "tensions"/"pressures" are those of the first tension and first pressure method.
With `--reference-tensions`/`--reference-pressures` (files of `a b gamma` / `label p` lines) the
maximum absolute and relative differences against them are computed, printed and stored.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
import warnings
from importlib.metadata import version
from pathlib import Path

import numpy as np


def finite_or_none(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def tension_map(tensions: dict) -> dict[str, float | None]:
    out = {}
    for (a, b), gamma in sorted(tensions.items(), key=lambda kv: (int(min(kv[0])), int(max(kv[0])))):
        lo, hi = sorted((int(a), int(b)))
        out[f"{lo}-{hi}"] = finite_or_none(gamma)
    return out


def pressure_map(pressures: dict) -> dict[str, float | None]:
    return {str(int(k)): finite_or_none(p) for k, p in sorted(pressures.items(), key=lambda kv: int(kv[0]))}


def read_reference(path: Path, n_keys: int) -> dict[str, float]:
    """`a b value` (n_keys = 2) or `label value` (n_keys = 1) lines -> {"a-b" or "label": value}."""
    out = {}
    for line in path.read_text().splitlines():
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        if n_keys == 2:
            lo, hi = sorted((int(fields[0]), int(fields[1])))
            out[f"{lo}-{hi}"] = float(fields[2])
        else:
            out[str(int(fields[0]))] = float(fields[1])
    return out


def compare(ours: dict[str, float | None], reference: dict[str, float]) -> dict:
    missing = sorted(set(reference) - set(ours))
    extra = sorted(set(ours) - set(reference))
    abs_diff, rel_diff, worst = 0.0, 0.0, None
    for key, ref in reference.items():
        value = ours.get(key)
        if value is None:
            continue
        d = abs(value - ref)
        if d > abs_diff:
            abs_diff, worst = d, key
        if ref != 0:
            rel_diff = max(rel_diff, d / abs(ref))
    return {
        "max_abs_diff": abs_diff,
        "max_rel_diff": rel_diff,
        "worst_key": worst,
        "missing": missing,
        "extra": extra,
        "compared": len(reference) - len(missing),
    }


def run_with_warnings(function, *args, **kwargs):
    """Call `function`, returning (result, seconds, [warning messages], error or None)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start = time.perf_counter()
        try:
            result, error = function(*args, **kwargs), None
        except Exception as exc:  # a refusal by the library is a result to report, not a crash
            result, error = None, f"{type(exc).__name__}: {exc}"
        seconds = time.perf_counter() - start
    messages = [f"{w.category.__name__}: {str(w.message).splitlines()[0]}" for w in caught]
    return result, seconds, messages, error


def parse_list(text: str, members: list[str], what: str) -> list[str]:
    if text == "all":
        return members
    if text == "none":
        return []
    chosen = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in chosen if t not in members]
    if unknown:
        sys.exit(f"run_foambryo: unknown {what} {unknown}; accepted: {', '.join(members)}, all")
    return chosen


def main() -> int:
    import foambryo
    from foambryo import PressureComputationMethod, TensionComputationMethod

    tension_members = [m.name for m in TensionComputationMethod]
    pressure_members = [m.name for m in PressureComputationMethod]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mesh", type=Path, help="multimaterial mesh: .rec (dw3d) or a meshio file with label1/label2")
    parser.add_argument("--json", type=Path, required=True, help="write the results here")
    parser.add_argument(
        "--method", default="YoungDupre",
        help=f"tension method(s), comma-separated, or 'all' ({', '.join(tension_members)}); default YoungDupre",
    )
    parser.add_argument(
        "--pressure", default="Variational",
        help=f"pressure method(s), comma-separated, 'all' or 'none' ({', '.join(pressure_members)}); "
        "default Variational",
    )
    parser.add_argument("--reference-tensions", type=Path, help="file of 'a b gamma' lines to compare with")
    parser.add_argument("--reference-pressures", type=Path, help="file of 'label p' lines to compare with")
    parser.add_argument("--max-tension-diff", type=float, help="exit 1 if the max |tension - reference| exceeds this")
    parser.add_argument("--max-pressure-diff", type=float, help="exit 1 if the max |pressure - reference| exceeds this")
    args = parser.parse_args()
    tension_methods = parse_list(args.method, tension_members, "tension method")
    pressure_methods = parse_list(args.pressure, pressure_members, "pressure method")
    if not tension_methods:
        sys.exit("run_foambryo: at least one tension method is needed")

    timings: dict[str, float] = {}
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = foambryo.dcel_mesh_from_file(args.mesh)
    timings["load"] = time.perf_counter() - start
    load_warnings = [f"{w.category.__name__}: {str(w.message).splitlines()[0]}" for w in caught]

    methods: dict[str, dict] = {}
    first_tensions = None
    for name in tension_methods:
        result, seconds, messages, error = run_with_warnings(
            foambryo.infer_tensions, mesh, mode=TensionComputationMethod[name],
        )
        timings[f"tension:{name}"] = seconds
        methods[name] = {
            "tensions": None if result is None else tension_map(result),
            "seconds": seconds,
            "warnings": messages,
            "error": error,
        }
        if name == tension_methods[0]:
            first_tensions = result

    pressure_results: dict[str, dict] = {}
    for name in pressure_methods:
        if first_tensions is None:
            pressure_results[name] = {"pressures": None, "seconds": 0.0, "warnings": [],
                                      "error": f"no tensions from {tension_methods[0]}"}
            continue
        result, seconds, messages, error = run_with_warnings(
            foambryo.infer_pressures, mesh, first_tensions, mode=PressureComputationMethod[name],
        )
        timings[f"pressure:{name}"] = seconds
        pressure_results[name] = {
            "pressures": None if result is None else pressure_map(result),
            "seconds": seconds,
            "warnings": messages,
            "error": error,
        }

    top_tensions = methods[tension_methods[0]]["tensions"]
    top_pressures = pressure_results[pressure_methods[0]]["pressures"] if pressure_methods else None
    report = {
        "peer": "foambryo",
        "version": version("foambryo"),
        "mesh_file": str(args.mesh),
        "mesh": {
            "points": int(len(mesh.v)),
            "triangles": int(len(mesh.f)),
            "materials": [int(m) for m in mesh.materials],
            "crop_faces": int(np.count_nonzero(mesh.crop_faces)),
            "load_warnings": load_warnings,
        },
        "tension_method": tension_methods[0],
        "pressure_method": pressure_methods[0] if pressure_methods else None,
        "tensions": top_tensions,
        "pressures": top_pressures,
        "timings_s": timings,
        "methods": methods,
        "pressure_methods": pressure_results,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "units": "tensions relative (mean 1 per junction-graph component); pressures in tension per mesh length unit",
    }

    check = {}
    if args.reference_tensions is not None and top_tensions is not None:
        check["tensions"] = compare(top_tensions, read_reference(args.reference_tensions, 2))
    if args.reference_pressures is not None and top_pressures is not None:
        check["pressures"] = compare(top_pressures, read_reference(args.reference_pressures, 1))
    if check:
        report["reference_check"] = check
        for what, result in check.items():
            print(
                f"{what}: max |diff| {result['max_abs_diff']:.3e} (max rel {result['max_rel_diff']:.3e}, "
                f"at {result['worst_key']}) over {result['compared']} values; missing {result['missing']}, "
                f"extra {result['extra']}",
                file=sys.stderr,
            )

    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    summary = ", ".join(f"{k} {v:.3f} s" for k, v in timings.items())
    print(f"foambryo {report['version']}: {args.mesh} -> {args.json} ({summary})", file=sys.stderr)
    for name, entry in {**methods, **pressure_results}.items():
        if entry["error"]:
            print(f"  {name}: refused: {entry['error'].splitlines()[0]}", file=sys.stderr)
    failed = False
    for what, limit in (("tensions", args.max_tension_diff), ("pressures", args.max_pressure_diff)):
        if limit is None:
            continue
        result = check.get(what)
        if result is None or result["missing"] or result["max_abs_diff"] > limit:
            print(f"run_foambryo: {what} do not match the reference within {limit:g}", file=sys.stderr)
            failed = True
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
