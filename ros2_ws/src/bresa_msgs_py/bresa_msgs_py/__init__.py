"""The Bresa graph's contract: topic names and types, QoS profiles and the conversions of its messages.

- ``topics``: default topic names and ``TopicNames`` (the ``topics.*`` parameters of every node), each
  topic's message type (``TOPIC_TYPES``, ``message_type``).
- ``qos``: the QoS profile of each topic.
- ``contract``: ``ContractError``, the field checks, ``to_stamp`` / ``from_stamp``.
- ``robot``: ``JointState``, ``Wrench``, ``EffortCommand`` (the 1 kHz streams).
- ``events``: ``ActionCommand``, ``ReflexEvent``, ``ActionResult``, ``CriticUpdate`` (on the
  ``bresa_interfaces`` messages of the same names), ``ActionLimits``.

Only this package (and the `*_node.py` modules) may import rclpy or message types; the modules here
that do so import them lazily, so that pure code can use the names without a ROS installation.
"""
