"""Shared helpers: the wire round trip of a message through its CDR serialization."""

import pytest


@pytest.fixture
def wire():
    """``msg`` serialized with rclpy and deserialized again, as a subscriber receives it."""
    from rclpy.serialization import deserialize_message, serialize_message

    def through(msg):
        data = serialize_message(msg)
        assert isinstance(data, bytes) and len(data) > 4
        return deserialize_message(data, type(msg))

    return through
