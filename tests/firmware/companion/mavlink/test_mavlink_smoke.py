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


def test_heartbeat_follows_mode_machine(rig):
    from firmware.modes import Mode

    rig.mode = Mode.ARMED
    hb = rig.wait_for(is_type("HEARTBEAT"))
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == Mode.ARMED and hb.system_status == M.MAV_STATE_ACTIVE
    rig.mode = Mode.FLYING
    rig.run(1100 * MS)
    hb = rig.wait_for(is_type("HEARTBEAT"))
    assert hb.base_mode & M.MAV_MODE_FLAG_GUIDED_ENABLED and hb.custom_mode == Mode.FLYING
    rig.mode = Mode.DISARMED
    rig.run(1100 * MS)
    hb = rig.wait_for(is_type("HEARTBEAT"))
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == M.MAV_STATE_STANDBY


def test_sys_status_sensor_bits_from_fresh_records(rig):
    rig.run(100 * MS)
    st = rig.wait_for(is_type("SYS_STATUS"))
    gyro = M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert st.onboard_control_sensors_present & gyro and st.onboard_control_sensors_health & gyro
    assert not st.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_3D_MAG  # no mag fed
    assert st.voltage_battery == 65535 and st.battery_remaining == -1  # no battery data


def test_statustext_long_texts_are_chunked(rig):
    rig.service.statustext(M.MAV_SEVERITY_INFO, "x" * 120)
    msgs = [m for m in rig.run(20 * MS) if m.get_type() == "STATUSTEXT"]
    assert [m.chunk_seq for m in msgs] == [0, 1, 2]
    assert len({m.id for m in msgs}) == 1 and msgs[0].id != 0
