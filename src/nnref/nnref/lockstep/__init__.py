"""The step protocol of the graph, without ROS: who waits for what, and when a step goes on.

Every decision a node makes about time lives here, as plain objects that take the time
(``now``, in seconds of whatever clock the caller runs on) and the steps as arguments, so that
they are tested without rclpy: the topic interface and its wiring (``topics``), the graph of
a scenario (``spec``), the per-step join of a node's inputs (``join``), the sensor sequence
rule and the input checks of every node (``sensors``), waiting for a step and holding
(``waiting``), the controller's, the compensator's and the plant's own rules (``controller``,
``compensator``, ``plant``). The ROS nodes (``nnref.nodes``) convert messages, run timers,
publish and report; they decide nothing of this themselves.
"""
