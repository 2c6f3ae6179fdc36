"""The Bresa graph's contract: topic names, QoS profiles and conversions on standard ROS 2 interfaces.

- ``topics``: default topic names and ``TopicNames`` (the ``topics.*`` parameters of every node).
- ``qos``: the QoS profile of each topic.
- ``contract``: ``ContractError``, the field checks, ``to_stamp`` / ``from_stamp``.
- ``robot``: ``JointState``, ``Wrench``, ``EffortCommand`` (the 1 kHz streams).
- ``events``: ``ActionCommand``, ``ReflexEvent``, ``ActionResult``, ``CriticUpdate``, ``ActionLimits``.

Only this package (and the `*_node.py` modules) may import rclpy or message types; the modules here
that do so import them lazily, so that pure code can use the names without a ROS installation.
"""
