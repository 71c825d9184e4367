"""The runtime every process shares: nodes, the lockstep and multi-process runtimes, the service
table, health heartbeats, LCM helpers and the command-line conventions (architecture §5)."""
