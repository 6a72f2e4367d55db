"""What every node runs on.

``parameters``: ROS parameters from the configuration dataclasses; ``node``: the node base
classes; ``main``: the Jazzy main() of every executable. The step protocol the nodes follow is
``nnref.lockstep`` (ROS-free).
"""
