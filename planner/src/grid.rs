//! Rectilinear grids with cubic-scale axes and multilinear interpolation.
