"""The vehicle's MAVLink face, split along what it does (as ArduPilot's GCS_MAVLink): the UDP link (``link``), the
process loop and its message table (``process``), commands, parameters, telemetry encoders, target decoding, FTP,
and the command line (``cli``). Pure parts (telemetry, targets, params, ftp) are unit-tested without a socket."""
