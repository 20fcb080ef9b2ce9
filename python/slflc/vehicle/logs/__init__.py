"""Flight logs of real autopilots (PX4 ULog, ArduPilot DataFlash) and of ``slflc fly``, read into
one flight table (:mod:`slflc.vehicle.logs.table`)."""
