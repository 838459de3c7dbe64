"""Board files: which device sits on which bus, which channel drives which actuator."""

from hal.boards.loader import BoardFile, BoardFileError, load_board, parse_board

__all__ = ["BoardFile", "BoardFileError", "load_board", "parse_board"]
