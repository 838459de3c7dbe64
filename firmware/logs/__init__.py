"""Flight logs (MCAP): format, tools and replay. The writer side is the companion service
:class:`firmware.companion.logger.McapLogger`.

Modules: :mod:`~firmware.logs.schemas` (topics and protobuf message types, Foxglove's where
they fit), :mod:`~firmware.logs.protobuf` (descriptor sets, fast codecs),
:mod:`~firmware.logs.mcap_writer` (crash-safe chunked writer), :mod:`~firmware.logs.scanner`
(tolerant reader), :mod:`~firmware.logs.reader` (decoded, column-wise), and the tools behind
``mcr log``: :mod:`~firmware.logs.info`, :mod:`~firmware.logs.plot`,
:mod:`~firmware.logs.export`, :mod:`~firmware.logs.recover`, :mod:`~firmware.logs.replay`;
``mcr bench log`` is :mod:`~firmware.logs.bench`.

Files open in Foxglove as they are (protobuf schemas embedded, zstd chunks, indexed).
"""
