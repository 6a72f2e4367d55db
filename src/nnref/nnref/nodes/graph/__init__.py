"""Running the graph with ROS.

``in_process``: the whole graph on one executor; ``config_files``: the generated config/*.yaml.
Which nodes run, with which arguments, is ``nnref.lockstep.spec`` (ROS-free).
"""
