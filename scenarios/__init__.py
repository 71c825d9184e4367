"""Maps and missions. Each scenario is a folder with `scenario.yaml` and a map_server map."""
