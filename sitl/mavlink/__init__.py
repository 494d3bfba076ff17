"""The vehicle's MAVLink face, split along what it does (as ArduPilot's GCS_MAVLink): target decoding here so far."""
