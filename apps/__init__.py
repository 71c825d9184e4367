"""Thin process entry points, the process table, the launcher and the command-line tools."""
