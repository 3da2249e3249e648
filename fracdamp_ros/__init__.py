"""fracdamp_ros: a shaft on two fractional-damping bearings, simulated in real time."""
__version__ = "0.1.0"
