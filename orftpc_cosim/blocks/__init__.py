"""The co-simulation slaves of the loop: the controller, the sensor-fault block and the road
block (all ``master.PythonSlave`` components), and the controller's settings."""
