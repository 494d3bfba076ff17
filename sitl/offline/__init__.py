"""Offline tools: nothing here talks to a vehicle. In-process flights and the paper's grid (``tiltrotor-sim``), gait
analysis and figures (``tiltrotor-gaits``), all on the same compiled autopilot and physics as the vehicle process."""
