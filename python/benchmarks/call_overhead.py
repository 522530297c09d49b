"""The Python call against the CLI on the same input: best-of-N wall seconds of `mechatlas infer`
(a process: start, read, mesh, infer, write the JSON) and of `mechatlas.infer` on the same file
and on the same labels as an array (the array read once beforehand), and their ratios. The
input is the demo's labels.tif (written by `mechatlas demo` into a temporary folder).

    MECHATLAS_BIN=…/release/mechatlas comparisons/.venv/bin/python python/benchmarks/call_overhead.py [--runs 5]
"""

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import mechatlas


def best(runs, call):
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    binary = os.environ.get("MECHATLAS_BIN", "mechatlas")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        subprocess.run([binary, "--quiet", "demo", "--out", tmp / "demo"], check=True, capture_output=True)
        labels_file = tmp / "demo" / "labels.tif"
        labels, spacing = mechatlas.read_labels(labels_file)
        rows = {}
        for what, cli_args, py_kwargs in (
            ("mesh", ["mesh", labels_file, "-o", tmp / "m.vtp"], None),
            ("infer", ["infer", labels_file, "--json", tmp / "r.json"], {}),
        ):
            cli = best(args.runs, lambda: subprocess.run([binary, "--quiet", *map(str, cli_args)], check=True, capture_output=True))
            if py_kwargs is None:
                by_path = best(args.runs, lambda: mechatlas.mesh(labels_file))
                by_array = best(args.runs, lambda: mechatlas.mesh(labels, spacing=spacing))
            else:
                by_path = best(args.runs, lambda: mechatlas.infer(labels_file).to_json())
                by_array = best(args.runs, lambda: mechatlas.infer(labels, spacing=spacing).to_json())
            rows[what] = {"cli_s": cli, "python_path_s": by_path, "python_array_s": by_array,
                          "python_path_over_cli": by_path / cli, "python_array_over_cli": by_array / cli}
        print(json.dumps({"input": "demo labels.tif " + "×".join(map(str, labels.shape)), "runs": args.runs, **rows}, indent=2))


if __name__ == "__main__":
    main()
