"""MCR flight software: loop, modes, controllers, allocation, parameters, companion."""

__version__ = "0.1.0"
