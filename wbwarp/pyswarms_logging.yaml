# Logging for pyswarms inside wbwarp (read by pyswarms through $LOG_CFG, set in
# wbwarp/__init__.py). Incremental: only the pyswarms logger's level is set, no handler
# is created, so pyswarms writes no report.log and leaves the caller's logging alone.
version: 1
incremental: true
loggers:
  pyswarms:
    level: WARNING
