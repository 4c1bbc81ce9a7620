"""WitMotion HWT905 recordings: the PC recorder's text files and the binary serial stream.

- :mod:`detector.io.witmotion.protocol`: the standard protocol's frames (11 bytes:
  ``0x55, type, 4 x int16 LE, checksum``), register scales and the encoder;
- :mod:`detector.io.witmotion.parser`: ``WitFrameParser``, the incremental parser of the
  binary stream (any chunking, checksum, resynchronisation, sample assembly);
- :mod:`detector.io.witmotion.binary`: ``read_witmotion_bin``, a captured stream as a
  trace (sample k stamped k / rate_hz: the stream carries no time);
- :mod:`detector.io.witmotion.text`: ``read_witmotion_txt``, the PC recorder's text
  files (chip clock or ``Time(s)`` column).
"""
