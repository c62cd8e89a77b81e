"""Rerun logging of grid maps, point clouds, poses and grid_map_visualization types."""
