//! Delaunay-watershed mesher (under construction)
