"""The pyvista picture of an atlas (``Result.plot(backend="pyvista")``): interfaces between cells
coloured by tension, or cells by pressure, the cell–medium interfaces translucent so that the
cell–cell interfaces show, rendered off screen to a PNG."""

import numpy as np

# The camera directions of the Rust renderer's views (from the point towards the centre), z up
# except when looking down z.
_VIEWS = {"iso": ((1.0, 1.0, 1.0), (0.0, 0.0, 1.0)), "x": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
          "y": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "z": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0))}


def png(atlas, path, field, view, size):
    """PNG bytes of `atlas` (a mechatlas.Mesh with the atlas fields) drawn with pyvista."""
    try:
        import pyvista as pv
    except ImportError as e:
        raise ImportError("Result.plot(backend=\"pyvista\") needs pyvista: pip install pyvista") from e
    if field not in ("tension", "pressure"):
        raise ValueError(f"the pyvista picture draws field tension or pressure, not `{field}`; backend=\"mechatlas\" draws stress glyphs")
    if view not in _VIEWS:
        raise ValueError(f"unknown view `{view}`; accepted: iso, x, y, z")
    poly = atlas.to_pyvista()
    a, b = np.asarray(poly.cell_data["label_a"]), np.asarray(poly.cell_data["label_b"])
    medium = a == 0
    if field == "tension":
        values, known = poly.cell_data["tension"], poly.cell_data["tension_determined"] != 0
        title = "tension (mean 1)"
    else:
        # A cell–cell interface shows the mean pressure of its two cells; a medium face its cell's.
        pa, pb = poly.cell_data["pressure_a"], poly.cell_data["pressure_b"]
        ka, kb = poly.cell_data["pressure_a_determined"] != 0, poly.cell_data["pressure_b_determined"] != 0
        values = np.where(medium, pb, 0.5 * (pa + pb))
        known = np.where(medium, kb, ka & kb)
        title = "pressure"
    poly.cell_data["shown"] = np.where(known, values, np.nan)
    plotter = pv.Plotter(off_screen=True, window_size=list(size))
    plotter.set_background("white")
    inner = poly.extract_cells(np.flatnonzero(~medium)) if field == "tension" else poly
    if inner.n_cells:
        plotter.add_mesh(inner, scalars="shown", cmap="viridis", nan_color="lightgrey", scalar_bar_args={"title": title})
    if field == "tension" and medium.any():
        plotter.add_mesh(poly.extract_cells(np.flatnonzero(medium)), color="lightgrey", opacity=0.15)
    direction, up = _VIEWS[view]
    centre = np.asarray(poly.center)
    plotter.camera_position = [tuple(centre + np.asarray(direction) * poly.length), tuple(centre), up]
    image = plotter.screenshot(None if path is None else str(path), return_img=True)
    plotter.close()
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()
