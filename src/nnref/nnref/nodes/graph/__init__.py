"""Running the graph.

``spec`` (ROS-free): nodes, parameter files, remaps and start counts per scenario;
``in_process``: the whole graph on one executor; ``config_files``: the generated config/*.yaml.
"""
