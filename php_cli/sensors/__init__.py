"""Sensors: pinhole cameras and their OpenCV renderer, weathers, IMU/GPS."""
