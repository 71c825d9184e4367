"""Shared foundation: the hybrid model, configuration, maps, node runtimes, the service table."""
