# Logging for pyswarms inside wbwarp (read by pyswarms through $LOG_CFG, set by
# wbwarp/fit/swarm_logging.py while pyswarms is imported or an optimiser is made).
# Incremental: only the pyswarms logger's level is set, no handler is created, so
# pyswarms writes no report.log and leaves the caller's logging alone.
version: 1
incremental: true
loggers:
  pyswarms:
    level: WARNING
