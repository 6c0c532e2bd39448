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


def test_state_topics_keep_two_seconds_of_frames_in_real_time_within_a_memory_bound():
    from its_sim_node.ros import qos

    assert qos.states(None, 10_000).depth == qos.STATES.depth  # as fast as possible: it waits
    assert qos.states(100.0, 2_000).depth == 200  # 2 s at 100 frames/s
    assert qos.states(10.0, 2_000).depth == qos.STATES.depth  # never fewer than 50
    big = qos.states(100.0, 5_400_000)  # 90,000 vertices: 64 MB hold 12, 50 are kept
    assert big.depth == qos.STATES.depth
    assert qos.states(1000.0, 100_000).depth == qos.HISTORY_BYTES // 100_000
    assert qos.states(100.0, 2_000).durability == qos.STATES.durability
