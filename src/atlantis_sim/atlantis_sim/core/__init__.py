"""The pure core of atlantis_sim (numpy only, no rclpy): the plant and its sensors."""

from .plant import CatamaranPlant, PlantParameters, PlantState, SensorReadings

__all__ = ["CatamaranPlant", "PlantParameters", "PlantState", "SensorReadings"]
