#!/usr/bin/env python3
"""Read back every mesh the study's sweep exported, with pyvista (issue 9, item 6).

Usage:
    comparisons/.venv/bin/python comparisons/study/validate_meshes.py SET_DIR [--rtol 1e-9]

For every `SET_DIR/meshes/<case>.vtp` this reads the file with pyvista, recomputes the interface
areas and cell volumes from the points, triangles and `label_a`/`label_b` cell data alone (the
functions of `comparisons/validate_export.py`, no mechatlas code), and compares them with the
`<case>.info.json` mechatlas wrote next to it. Writes `SET_DIR/pyvista.json` with the number of
meshes checked and every problem found; exits 1 if there is any.
"""
from __future__ import annotations

import argparse
import io
import json
import sys
from contextlib import redirect_stdout
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import validate_export as ve  # noqa: E402


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("set_dir", type=Path)
    ap.add_argument("--rtol", type=float, default=1e-9)
    args = ap.parse_args(argv)
    meshes = sorted((args.set_dir / "meshes").glob("*.vtp"))
    problems: list[str] = []
    worst_files = 0
    for path in meshes:
        info_path = path.with_name(path.name[: -len(".vtp")] + ".info.json")
        try:
            info = json.loads(info_path.read_text())
            points, tris, labels, crop = ve.read_vtk_like(path)
            _, interfaces, volumes = ve.measures(points, tris, labels, crop)
            with redirect_stdout(io.StringIO()):
                found = ve.compare(path, interfaces, volumes, info, args.rtol)
        except (OSError, ValueError, ve.CheckError) as e:
            found = [f"{path}: {e}"]
        problems += found
        worst_files += bool(found)
    report = {"checked": len(meshes), "failed": worst_files, "rtol": args.rtol, "problems": problems}
    (args.set_dir / "pyvista.json").write_text(json.dumps(report, indent=1))
    print(f"pyvista read back {len(meshes)} meshes: {worst_files} with problems")
    for p in problems[:20]:
        print("  " + p, file=sys.stderr)
    return 1 if problems or not meshes else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
