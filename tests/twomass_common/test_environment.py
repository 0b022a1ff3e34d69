"""The ROS environment a CLI session needs, checked before rclpy starts."""

from __future__ import annotations

import pytest

from twomass_common.environment import check_environment
from twomass_common.errors import ConfigError


@pytest.mark.parametrize("dom", ["abc", "300", "-1", "", "٣"])
def test_bad_domains_are_refused(dom: str) -> None:
    """Anything but an integer from 0 to 232 is one ConfigError."""
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID"):
        check_environment({"ROS_DOMAIN_ID": dom, "HOME": "/root"})


def test_good_environments_pass() -> None:
    """Domains 0 and 232, no domain, and a log folder without HOME are fine."""
    for env in ({"ROS_DOMAIN_ID": "0", "HOME": "/h"}, {"ROS_DOMAIN_ID": "232", "HOME": "/h"},
                {"HOME": "/h"}, {"ROS_LOG_DIR": "/tmp"}):
        check_environment(env)
    with pytest.raises(ConfigError, match="HOME is not set"):
        check_environment({"ROS_DOMAIN_ID": "5"})
