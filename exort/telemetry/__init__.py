"""Telemetry: the preallocated sample ring (``ring``) and its consumers, none of which runs in the loop.

- ``ring``: the ring buffer and the loop's ``SampleLayout`` (the loop's only telemetry work is a push).
- ``rerun_writer``: rows -> Rerun ``send_columns``, one entity per signal group (``entities``), drained by
  a background thread (``drain``) at 10 Hz; ``sinks``: spawn / connect / serve / save; ``blueprint``:
  the default layout shipped with every recording; ``robot_view``: the 3D arms; ``events``: safety
  events as TextLog.
- ``flight_recorder``: the last N seconds in memory, dumped as .rrd + CSV on FAULT or ESTOP.
- ``session``: all of the above wired to one run of ``exort run``.

Review of a recorded session: ``exort.replay`` (.rrd) and ``exort.report`` (one-page PNG/PDF).
"""
