"""What every node runs on.

``parameters``: ROS parameters from the configuration dataclasses; ``node``: the node base
classes; ``join``: the lockstep step join; ``main``: the Jazzy main() of every executable.
"""
