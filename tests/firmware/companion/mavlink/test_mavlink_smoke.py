from mavlink_rig import MS, M, is_type


def test_heartbeat_and_streams(rig):
    msgs = rig.run(1100 * MS)
    types = {m.get_type() for m in msgs}
    assert "HEARTBEAT" in types and "ATTITUDE" in types, types
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"][0]
    assert hb.type == M.MAV_TYPE_COAXIAL
    assert hb.autopilot == M.MAV_AUTOPILOT_GENERIC
    print(sorted(types))
    print(rig.service.stats())
    assert rig.wait_for(is_type("SYS_STATUS"))
