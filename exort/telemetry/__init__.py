"""Telemetry: the preallocated sample ring (``ring``) and its consumers, none of which runs in the loop's process.

- ``ring``: the ring buffer in shared memory and the loop's ``SampleLayout`` (the loop's only telemetry
  work is filling a row and a push).
- ``child``: a consumer in a child process that drains its own reader of the ring (the session record,
  ``exort.records.record``, the live Rerun writer and the flight recorder all run that way).
- ``rerun_writer``: rows -> Rerun ``send_columns``, one entity per signal group (``entities``), in the
  writer process of ``live_writer`` at 10 Hz; ``sinks``: spawn / connect / serve / save; ``blueprint``:
  the default layout shipped with every recording; ``robot_view``: the 3D arms; ``events``: safety
  events as TextLog.
- ``flight_recorder``: the last N seconds in memory, dumped as .rrd + CSV on FAULT or ESTOP.
- ``session``: all of the above wired to one run of ``exort run``.

Review of a recorded session: ``exort.records.replay`` (.rrd) and ``exort.records.report`` (one-page PNG/PDF).
"""
