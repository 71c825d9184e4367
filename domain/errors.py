"""The one base of every "bad input" error a library raises: a file, a value or a log a user gave
us that cannot be used. Libraries subclass it with their own names (`ConfigError`, ...); entry
points (`runtime.cli.run_main`) turn any of them into one line and exit status 2."""


class InputError(Exception):
    """Something the user gave us is unusable; the message says what and where."""
