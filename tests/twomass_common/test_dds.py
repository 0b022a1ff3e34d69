"""The Fast DDS defaults every twomass process starts with."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from tests.conftest import next_domain_id
from twomass_common.dds import PROFILES, PROFILES_ENV, use_twomass_profiles

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profiles_are_default_profiles_with_short_periods() -> None:
    root = ET.parse(PROFILES).getroot()
    writer = root.find("f:profiles/f:data_writer", NS)
    part = root.find("f:profiles/f:participant", NS)
    assert writer is not None and part is not None
    assert writer.get("is_default_profile") == part.get("is_default_profile") == "true"
    hb = writer.find("f:times/f:heartbeatPeriod", NS)
    lease = part.find("f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", NS)
    for period in (hb, lease):
        assert period is not None
        seconds = int(period.findtext("f:sec", "", NS)) + \
            int(period.findtext("f:nanosec", "", NS)) * 1e-9
        assert 0 < seconds <= 0.5


def test_set_where_missing_and_a_users_own_file_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PROFILES_ENV, raising=False)
    use_twomass_profiles()
    assert os.environ[PROFILES_ENV] == str(PROFILES)
    monkeypatch.setenv(PROFILES_ENV, "/etc/my_profiles.xml")
    use_twomass_profiles()
    assert os.environ[PROFILES_ENV] == "/etc/my_profiles.xml"


def test_a_node_process_reads_them_without_a_word_from_fast_dds() -> None:
    """rclpy.init in a node process with the file: Fast DDS parses it (a bad file makes
    it print an error) and the process sees it in its environment."""
    code = ("import os, rclpy\n"
            "from twomass_nodes.executor import init_or_refuse\n"
            "assert init_or_refuse([])\n"
            "n = rclpy.create_node('dds_probe')\n"
            f"print(os.environ[{PROFILES_ENV!r}])\n"
            "n.destroy_node(); rclpy.shutdown()\n")
    env = {k: v for k, v in os.environ.items() if k != PROFILES_ENV}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(next_domain_id()))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == str(PROFILES)
    assert "rror" not in res.stderr, res.stderr
