//! CGAL Mesh_3 baseline (under construction)
