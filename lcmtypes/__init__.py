"""LCM message types. The `*.lcm` files are the source; `make types` runs lcm-gen to write
the Python modules beside them (not committed). Every type is flat and has no package, so
each generated module is importable as `lcmtypes.<name>_lcmt`."""
