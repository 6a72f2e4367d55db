"""Robustness study runner (issue 12): grids of ROS-free closed-loop runs on Dask distributed."""
