"""Board files: the shipped example loads; every mistake is one line naming key and problem."""

import copy
import tomllib
from importlib import resources

import pytest

from hal.boards import BoardFileError, load_board, parse_board


def _example(name: str = "overo-summit-pca9685") -> dict:
    return tomllib.loads(resources.files("hal.boards").joinpath(f"{name}.toml").read_text())


@pytest.mark.parametrize("name", ["overo-summit", "overo-summit-pca9685", "overo-summit-can"])
def test_shipped_boards_load(name):
    b = load_board(name)
    assert b.imus[0]["rotation_deg"] == (180.0, 0.0, 0.0)
    assert sorted(e["index"] for e in b.escs) == [0, 1]
    assert sorted(s["index"] for s in b.servos) == [0, 1]


def test_shipped_overo_summit_matches_the_vehicle():
    b = load_board("overo-summit")
    assert [i["chip"] for i in b.imus] == ["mpu9250"] and b.imus[0]["bus"] == "spi"
    assert [x["chip"] for x in b.baros] == ["ms5611"]
    assert [(s["name"], s["index"]) for s in b.servos] == [("roll_pair", 0), ("pitch_pair", 1)]
    assert [(e["name"], e["index"], e["rate_hz"]) for e in b.escs] == [
        ("upper", 0, 400.0),
        ("lower", 1, 400.0),
    ]
    assert b.loop_rate_hz == 500


def _bad(mutate, match, name="overo-summit-pca9685"):
    data = _example(name)
    mutate(data)
    with pytest.raises(BoardFileError) as ei:
        parse_board(data, "b.toml")
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("board file b.toml")
    assert match in msg, msg


def test_errors_name_the_key():
    _bad(lambda d: d["imu"][0].pop("device"), "[[imu]] 'imu0': key 'device' is missing")
    _bad(lambda d: d["imu"][0].update(gyro_range_dps=300), "'gyro_range_dps' = 300 not one of")
    _bad(lambda d: d["imu"][0].update(spi_write_hz=8_000_000), "'spi_write_hz' = 8000000 outside")
    _bad(lambda d: d["imu"][0].update(rotation_deg=[1, 2]), "'rotation_deg' must be a list of 3")
    _bad(lambda d: d["baro"][0].update(adress=0x77), "unknown key 'adress'")
    _bad(lambda d: d["baro"][0].update(osr="high"), "'osr' must be an integer")
    _bad(lambda d: d.update(servos=[]), "unknown table [servos]")
    _bad(lambda d: d["servo"][1].update(channel=0), "already used by 'roll_pair'")
    _bad(lambda d: d["servo"][1].update(index=0), "index 0 already used by 'roll_pair'")
    _bad(lambda d: d["servo"][0].update(rate_hz=50.0), "differs from pwm_chip 'pca0'")
    _bad(lambda d: d["servo"][0].update(pwm_chip="pca9"), "pwm_chip 'pca9' is not a [[pwm_chip]]")
    _bad(lambda d: d["servo"][0].update(trim_us=450.0), "neutral_us + trim_us outside")
    _bad(lambda d: d["esc"][0].update(rate_hz=600.0), "rate_hz 600 outside 50..490 for pwm")
    _bad(lambda d: d["esc"][0].update(driver="dronecan", esc_index=0), "needs a [can] table")
    _bad(lambda d: d["esc"][0].pop("chip"), "key 'chip' (pwmchip number) is missing")
    _bad(lambda d: d["esc"][1].update(chip=0), "output ('sysfs', 0, 0) already used by 'upper'")
    _bad(lambda d: d.pop("imu"), "no [[imu]]")
    _bad(lambda d: d["imu"][0].update(name="baro0"), "name 'baro0' used twice")
    _bad(lambda d: d["pwm_chip"][0].update(rate_hz=2000.0), "'rate_hz' = 2000.0 outside")


def test_rt_table_belongs_to_mcr_rt_and_is_accepted():
    data = _example()
    data["rt"] = {"priority": 80, "cpu": 1}
    assert parse_board(copy.deepcopy(data), "b.toml").name


def test_oneshot_and_can_variants():
    data = _example()
    data["esc"][0].update(protocol="oneshot125", rate_hz=2000.0, stop_us=None)
    data["esc"][0].pop("stop_us")
    data["esc"][0].pop("min_us")
    data["esc"][0].pop("max_us")
    b = parse_board(data, "b.toml")
    e = b.escs[0]
    assert (e["stop_us"], e["min_us"], e["max_us"]) == (125.0, 125.0, 250.0)
    data = _example()
    data["can"] = {"interface": "virtual", "channel": "x", "node_id": 10}
    data["esc"] = [
        {"name": "upper", "index": 0, "driver": "dronecan", "esc_index": 0, "node_id": 20},
        {"name": "lower", "index": 1, "driver": "dronecan", "esc_index": 1},
    ]
    b = parse_board(data, "b.toml")
    assert [e["esc_index"] for e in b.escs] == [0, 1]


def test_unreadable_and_not_toml(tmp_path):
    with pytest.raises(BoardFileError, match="cannot read"):
        load_board(tmp_path / "nope.toml")
    p = tmp_path / "x.toml"
    p.write_text("[board\n")
    with pytest.raises(BoardFileError, match="not valid TOML"):
        load_board(p)
    with pytest.raises(BoardFileError, match="no shipped board file named 'gumstix'"):
        load_board("gumstix")
