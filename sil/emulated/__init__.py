"""Register-level emulators of the board's chips, plugged in at the bus boundary.

They stand in for python-periphery's ``I2C``/``SPI`` objects (:mod:`sil.emulated.bus`), so
the real drivers, the real bus layer (:mod:`hal.linux`) and its errno translation all run
unchanged. Physical values come from a callable source (``t_ns -> sample``), e.g. the SIL
sensor models, and are encoded into registers the way the chip would.
"""
