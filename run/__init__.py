"""The runners: the supervisor of a local fleet, the in-process runner, progress, replay serving
and the secure configuration (fleet run, replay, video, secure-config)."""
