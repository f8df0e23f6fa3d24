"""SUMO I/O for sumo-truck-energy: networks, routes, operating cycles, traffic runs."""
