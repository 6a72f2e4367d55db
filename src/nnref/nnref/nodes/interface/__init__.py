"""The graph's public interface: topics and wiring, messages, QoS.

``topics`` (ROS-free): names, types, who publishes and subscribes what; ``messages``: the
message classes and every conversion; ``qos``: the profiles.
"""
