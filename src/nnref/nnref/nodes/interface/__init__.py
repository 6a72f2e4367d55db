"""The graph's public interface on the ROS side: messages and QoS.

``messages``: the message classes and every conversion; ``qos``: the profiles. The topic
names, types and wiring are ``nnref.lockstep.topics`` (ROS-free).
"""
