"""AsahiKASEI AK8963 3-axis magnetometer, as the MPU-9250's auxiliary I2C slave.

Datasheet: AK8963 (MS1356-E-02), section 8 "Registers" (8.1 map, 8.3 descriptions),
section 6.3/6.4 operating modes. Used here only through the MPU-9250's I2C master
(:mod:`hal.drivers.invensense.mpu9250`), so every access is a step the master performs on
its sample clock; nothing here touches a bus.
"""

from __future__ import annotations

I2C_ADDR = 0x0C  # datasheet 6.5.1 (CAD1 = CAD0 = 0)
WIA = 0x00  # 8.3.1 Device ID
WIA_VALUE = 0x48
ST1 = 0x02  # 8.3.3 bit0 DRDY, bit1 DOR (data overrun)
HXL = 0x03  # 8.3.4 HXL..HZH, little-endian two's complement
ST2 = 0x09  # 8.3.5 bit3 HOFL (magnetic sensor overflow), bit4 BITM (mirror of CNTL1 BIT)
CNTL1 = 0x0A  # 8.3.6 bit4 BIT (0: 14-bit, 1: 16-bit), bits3-0 MODE
CNTL2 = 0x0B  # 8.3.7 bit0 SRST
ASAX = 0x10  # 8.3.11 sensitivity adjustment, fuse ROM

ST1_DRDY = 0x01
ST2_HOFL = 0x08
ST2_BITM = 0x10

MODE_POWER_DOWN = 0x00
MODE_CONT2_16BIT = 0x16  # continuous measurement mode 2 (100 Hz), 16-bit output (6.4.3)
MODE_FUSE_ROM = 0x0F

GAUSS_PER_LSB_16BIT = 0.0015  # 0.15 uT/LSB (datasheet 5.1 "Measurement data output")
RANGE_UT = 4912.0  # +-4912 uT measurement range (5.1)
READ_LEN = 8  # ST1, HXL..HZH, ST2: reading ST2 ends the data-protection window (6.4.3.2)


def asa_factor(asa: int) -> float:
    """Sensitivity adjustment of 8.3.11: Hadj = H * ((ASA - 128) * 0.5 / 128 + 1)."""
    return (asa - 128) * 0.5 / 128.0 + 1.0


# Start-up through the master, one step per entry: (kind, register, value/length, wait ns).
# "w" writes one byte (SLV0 in write mode, then disabled); "r" reads into EXT_SENS_DATA.
# Waits: the master runs once per MPU sample (1 kHz here), so 3 ms covers at least two
# master cycles; soft reset 10 ms (the datasheet's power-on time is 50 us; margin for the
# fuse-ROM reload); mode changes need >= 100 us in power-down first (6.3).
STARTUP: tuple[tuple[str, int, int, int], ...] = (
    ("w", CNTL2, 0x01, 10_000_000),
    ("r", WIA, 1, 3_000_000),
    ("w", CNTL1, MODE_FUSE_ROM, 3_000_000),
    ("r", ASAX, 3, 3_000_000),
    ("w", CNTL1, MODE_POWER_DOWN, 3_000_000),
    ("w", CNTL1, MODE_CONT2_16BIT, 3_000_000),
)
