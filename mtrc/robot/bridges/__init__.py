"""Backends for real robots, each imported lazily by the backend registry (``registry.py``).

- ``ros1``: ``ros1.py`` (+ ``ros1_msgs.py``, ``msg/``), Debian's rospy
  (``tools/system-deps.sh``), settings ``Ros1BridgeSettings`` (TOML ``[ros1]``).
- ``ros2``: ``ros2.py`` (+ ``ros2_types.py``), cyclonedds (``mtrc[bridges]``),
  ``Ros2BridgeSettings`` (``[ros2]``).
- ``fri``: ``fri.py`` (+ ``fri_packets.py``), plain UDP, ``FriBridgeSettings`` (``[fri]``).
- ``can``: ``can.py`` (+ ``shadow_hand_example.dbc``), python-can and cantools
  (``mtrc[bridges]``), ``CanBridgeSettings`` (``[can]``).

Shared pieces: ``common.py`` (errors, ``BridgeBase``, inbox, backoff, joint names),
``ros_goals.py`` (the TAMS topics' goals for both ROS versions); their settings models are
``mtrc.bridge_settings`` (pydantic only, so ``mtrc.config`` holds them without any robot import).
Nothing here imports a bridge or a middleware; only ``registry.create_backend`` does, on demand.
"""
