"""ROS 2 glue: the nodes of the graph, converting messages at the edge."""
