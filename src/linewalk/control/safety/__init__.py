"""The safety supervisor above every strategy: the speed envelope, stop-and-cool, the no-progress
watchdog and the battery reserve. It imports no strategy."""
