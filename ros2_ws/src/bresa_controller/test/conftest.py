"""The controller tests' shared fixture (helpers they import by name: ``controller_test_helpers``)."""

import pytest

from controller_test_helpers import write_test_critic


@pytest.fixture(scope="module")
def critic_file(tmp_path_factory):
    """A critic file of random 16-16 twin networks on the maze's (s, a), version 1."""
    return write_test_critic(tmp_path_factory.mktemp("critic") / "critic.pt", 1)
