"""ITS's Fast DDS profile: used unless the user names profiles of their own."""

import os
import xml.etree.ElementTree as ElementTree

from its_sim_node.ros import middleware

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_makes_every_writer_ask_for_acknowledgements_within_milliseconds():
    writer = ElementTree.parse(middleware.PROFILES).getroot().find("p:data_writer", NS)
    assert writer.get("is_default_profile") == "true"
    period = writer.find("p:times/p:heartbeatPeriod", NS)
    seconds = int(period.find("p:sec", NS).text) + int(period.find("p:nanosec", NS).text) / 1e9
    assert 0 < seconds <= 0.02


def test_a_profiles_file_the_user_names_is_kept(monkeypatch):
    for variable in middleware.VARIABLES:
        monkeypatch.delenv(variable, raising=False)
    assert middleware.use_profiles() == str(middleware.PROFILES)
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", "/etc/mine.xml")
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE")
    assert middleware.use_profiles() == "/etc/mine.xml"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in os.environ
